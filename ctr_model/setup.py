import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'ctr_model'
# The rig's parameter file is shared by all packages and lives at the repository root;
# it is installed into this package's share folder (share/ctr_model/config/rig.yaml).
here = os.path.dirname(os.path.abspath(__file__))
shared_config = sorted(glob(os.path.join(here, '..', 'config', '*.yaml')))

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/rviz', glob('rviz/*.rviz')),
        ('share/' + package_name + '/config', [os.path.relpath(p, here) for p in shared_config]),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='CTR rig maintainers',
    maintainer_email='maintainers@ctr-rig.dev',
    description='Mechanics of a two-tube concentric-tube robot and the model node.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},  # colcon picks pytest from here
    entry_points={
        'console_scripts': [
            'model_node = ctr_model.node.model_node:main',
            'ctr_model = ctr_model.__main__:main',
        ],
    },
)
