from glob import glob

from setuptools import find_packages, setup

package_name = 'rrrobot_gaits'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/gaits', glob('gaits/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='RRRobot maintainers',
    maintainer_email='maintainers@rrrobot.invalid',
    description='RRRobot gaits of the paper, PD tracking, the gait controller and keyboard teleop.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'gait_controller = rrrobot_gaits.gait_node:main',
            'teleop_keyboard = rrrobot_gaits.teleop:main',
        ],
    },
)
