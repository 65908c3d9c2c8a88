from glob import glob

from setuptools import find_packages, setup

package_name = 'ctr_rig_driver'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='CTR rig maintainers',
    maintainer_email='maintainers@ctr-rig.dev',
    description='Simulated concentric-tube rig, twist controller, recorder and experiment tools.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},  # colcon picks pytest from here
    entry_points={
        'console_scripts': [
            'rig_driver = ctr_rig_driver.nodes.rig_driver:main',
            'twist_controller = ctr_rig_driver.nodes.twist_controller:main',
            'recorder = ctr_rig_driver.nodes.recorder:main',
            'experiment = ctr_rig_driver.experiment.cli:main',
            'analyze = ctr_rig_driver.analysis.cli:analyze_main',
            'calibrate = ctr_rig_driver.analysis.cli:calibrate_main',
            'demo = ctr_rig_driver.demo:main',
        ],
    },
)
