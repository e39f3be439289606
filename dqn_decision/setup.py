from setuptools import find_namespace_packages, setup

package_name = "dqn_decision"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_namespace_packages(include=[package_name, package_name + ".*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    package_data={package_name: ["data/*"]},
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Bionic Dog maintainers",
    maintainer_email="maintainers@bionic-dog.invalid",
    description="Decision: the runtime of a Bionic Dog policy (gait generators, action sets, observations, policy loading); publishes joint targets.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "dqn_decision = dqn_decision.node:main",
            "dog-patrol = dqn_decision.patrol_node:main",
        ]
    },
)
