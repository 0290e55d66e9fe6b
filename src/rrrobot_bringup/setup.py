from setuptools import find_packages, setup

package_name = 'rrrobot_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed', 'layouts/*.json']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/layouts', ['rrrobot_bringup/layouts/rrrobot.json']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='RRRobot maintainers',
    maintainer_email='maintainers@rrrobot.invalid',
    description='The rrrobot command line: launch, simulate, record, play, info, teleop, figures.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'rrrobot = rrrobot_bringup.cli:run',
            'robot_markers = rrrobot_bringup.marker_node:main',
        ],
    },
)
