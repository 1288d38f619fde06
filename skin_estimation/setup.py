from setuptools import find_packages, setup

package_name = 'skin_estimation'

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
        'The estimator node (filtering, geometry, curvature) and the learner node '
        '(stiffness learning action).'
    ),
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'estimator = skin_estimation.executables:estimator',
            'learner = skin_estimation.executables:learner',
        ],
    },
)
