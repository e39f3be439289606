from setuptools import find_namespace_packages, setup

package_name = "sim_bridge"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_namespace_packages(include=[package_name, package_name + ".*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    package_data={},
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Bionic Dog maintainers",
    maintainer_email="maintainers@bionic-dog.invalid",
    description="Perception: MuJoCo simulation of the Bionic Dog; publishes joint states, IMU, odometry, reward and clock; applies joint efforts.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["sim_bridge = sim_bridge.node:main", "dog-urdf = sim_bridge.urdf:main"]},
)
