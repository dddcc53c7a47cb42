from glob import glob

from setuptools import find_packages, setup

package_name = 'vcable_ros'

# Every executable of interfaces.md: `ros2 run vcable_ros <name>` finds it in
# <prefix>/lib/vcable_ros (setup.cfg), the venv finds it on PATH.
EXECUTABLES = (
    'trajectory_node', 'ik_node', 'mobility_node', 'winch_sim_node', 'markers_node',
    'vcable_bringup',
    'vcable_record', 'vcable_ik', 'vcable_mobility', 'vcable_validate', 'vcable_plot',
    'vcable_tension_map', 'vcable_phase_plane',
)

setup(
    name=package_name,
    version='0.1.0',
    # Only the package: bags/, benchmarks/ and test/ are the repository's, not an install's.
    packages=find_packages(include=['vcable_ros', 'vcable_ros.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'LICENSE']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/mechanisms', glob('config/mechanisms/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='vcable_ros maintainers',
    maintainer_email='maintainers@vcable-ros.invalid',
    description='V-shaped cable-driven parallel mechanism on an elliptical trajectory '
                '(ROS 2 Jazzy).',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [f'{name} = vcable_ros.entry:{name}' for name in EXECUTABLES],
    },
)
