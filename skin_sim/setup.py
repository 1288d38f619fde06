from glob import glob

from setuptools import find_packages, setup

package_name = 'skin_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # Also under share/, for users who look for them there; the plant reads the copies in the
        # python package (skin_sim.presets.PRESET_DIR).
        (f'share/{package_name}/presets/materials', glob('skin_sim/presets/materials/*.yaml')),
        (f'share/{package_name}/presets/skins', glob('skin_sim/presets/skins/*.yaml')),
    ],
    package_data={package_name: ['presets/materials/*.yaml', 'presets/skins/*.yaml']},
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='skin stack maintainers',
    maintainer_email='skin-stack@example.org',
    description=(
        'Physically based simulator of robotic skins on a stack of soft segments (pure '
        'Python, no rclpy).'
    ),
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
        ],
    },
)
