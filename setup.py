from glob import glob

from setuptools import find_packages, setup

package_name = 'vcable_ros'

# Every executable of interfaces.md: `ros2 run vcable_ros <name>` finds it in
# <prefix>/lib/vcable_ros (setup.cfg), the venv finds it on PATH.
CONSOLE_SCRIPTS = {
    'trajectory_node': 'vcable_ros.nodes.trajectory:main',
    'ik_node': 'vcable_ros.nodes.ik:main',
    'mobility_node': 'vcable_ros.nodes.mobility:main',
    'winch_sim_node': 'vcable_ros.nodes.winch_sim:main',
    'vcable_bringup': 'vcable_ros.nodes.bringup:main',
    'vcable_record': 'vcable_ros.bag.record:main',
    'vcable_ik': 'vcable_ros.cli.ik:main',
    'vcable_mobility': 'vcable_ros.cli.mobility:main',
    'vcable_validate': 'vcable_ros.bag.validate:main',
    'vcable_plot': 'vcable_ros.bag.plot:main',
}

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/mechanisms', glob('config/mechanisms/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='vcable_ros maintainers',
    maintainer_email='maintainers@vcable-ros.invalid',
    description='V-shaped cable-driven parallel mechanism on an elliptical trajectory (ROS 2 Jazzy).',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in CONSOLE_SCRIPTS.items()],
    },
)
