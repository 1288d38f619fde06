from setuptools import find_packages, setup

package_name = 'skin_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='skin stack maintainers',
    maintainer_email='skin-stack@example.org',
    description=(
        'Feedforward, PD and combined curvature control of skin-driven segments and stacks: '
        'the controller and reference nodes.'
    ),
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'controller = skin_control.executables:controller',
            'reference = skin_control.executables:reference',
            'tip = skin_control.executables:tip',
        ],
    },
)
