from setuptools import find_packages, setup

package_name = 'ctr_msgs_py'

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
    maintainer='CTR rig maintainers',
    maintainer_email='maintainers@ctr-rig.dev',
    description='Topic contract of the concentric-tube rig: names, QoS, validation, conversions.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},  # colcon picks pytest from here
)
