from setuptools import find_packages, setup

package_name = 'skin_driver'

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
        'The driver node (sim, serial and I2C backends), the serial protocol codec and '
        'the serial device twin.'
    ),
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'driver = skin_driver.executables:driver',
            'device = skin_driver.executables:device',
        ],
    },
)
