from setuptools import find_packages, setup

package_name = 'pgde_core'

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
    maintainer='PGDE developers',
    maintainer_email='pgde@example.org',
    description='Voxel body grids shared by the PGDE packages.',
    license='Apache-2.0',
    entry_points={'console_scripts': []},
)
