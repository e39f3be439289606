from setuptools import find_namespace_packages, setup

package_name = "dog_common"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_namespace_packages(include=[package_name, package_name + ".*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    package_data={package_name: ["robots/*/*.xml", "robots/*/*.yaml", "dds/*.xml"]},
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Bionic Dog maintainers",
    maintainer_email="maintainers@bionic-dog.invalid",
    description="Ground floor of Bionic Dog: robot registry and specs, command types, attitude helpers, ROS helpers, parameters and flags from dataclasses, strict JSON.",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
