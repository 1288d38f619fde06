from setuptools import find_packages, setup

package_name = 'skin_bag'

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
        'Recording, playback, offline replay and reports of skin sessions as MCAP rosbag2 bags.'
    ),
    license='Apache-2.0',
    tests_require=['pytest'],
    # replay is a plain script: setuptools' entry-point wrapper imports importlib.metadata to find
    # its function, 35-50 ms of a command CI runs on every reference bag (issue 26's benchmark).
    scripts=['scripts/replay'],
    entry_points={
        'console_scripts': [
            'record = skin_bag.executables:record',
            'play = skin_bag.executables:play',
            'info = skin_bag.executables:info',
            'recover = skin_bag.executables:recover',
            'report = skin_bag.executables:report',
        ],
    },
)
