from setuptools import find_packages, setup

package_name = 'skin_testing'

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
        'The test helpers of the skin stack, for its tests and benchmarks: the process-graph '
        'harness, in-process fixtures, the reliability table, stand-in devices and stacks.'
    ),
    license='Apache-2.0',
    tests_require=['pytest'],
)
