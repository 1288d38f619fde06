from setuptools import find_packages, setup

package_name = 'skin_viz'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # The Foxglove layout of a two-segment robot (README: live in Foxglove).
        ('share/' + package_name + '/foxglove', ['foxglove/skin.json']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='skin stack maintainers',
    maintainer_email='skin-stack@example.org',
    description=(
        "The stack's shape live: MarkerArray and tip poses for RViz and Foxglove, a live "
        'Foxglove WebSocket server, a Rerun browser view, and bag to .rrd conversion.'
    ),
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'viz = skin_viz.executables:viz',
            'rrd = skin_viz.executables:rrd',
        ],
    },
)
