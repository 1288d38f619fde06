from glob import glob

from setuptools import find_packages, setup

package_name = 'skin_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*_launch.py')),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.xml')),
        ('share/' + package_name + '/config/stacks', glob('config/stacks/*.yaml')),
        ('share/' + package_name + '/config/paper', glob('config/paper/*.yaml')),
        ('share/' + package_name + '/config/validation', glob('config/validation/*.yaml')),
        ('share/' + package_name + '/config/calibration', glob('config/calibration/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='skin stack maintainers',
    maintainer_email='skin-stack@example.org',
    description=(
        'Configuration (skins, materials, stacks), launch files, the DDS loopback profile, '
        'the session command and the calibration tools of the skin stack.'
    ),
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'session = skin_bringup.executables:session',
            'container = skin_bringup.executables:container',
            'calibrate = skin_bringup.executables:calibrate',
            'validate = skin_bringup.executables:validate',
        ],
    },
)
