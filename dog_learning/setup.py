from setuptools import Extension, find_namespace_packages, setup

package_name = "dog_learning"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_namespace_packages(include=[package_name, package_name + ".*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    package_data={package_name: []},
    include_package_data=True,
    install_requires=["setuptools"],
    # The env's physics steps in C (dog_learning/substeps.py loads it with ctypes); optional: without a compiler the
    # env steps in numpy, with the same results.
    ext_modules=[Extension(package_name + "._pd_substeps", sources=[package_name + "/csrc/pd_substeps.c"],
                           extra_compile_args=["-O2", "-ffp-contract=off"], optional=True)],
    zip_safe=False,
    maintainer="Bionic Dog maintainers",
    maintainer_email="maintainers@bionic-dog.invalid",
    description="Learning for Bionic Dog: the Gymnasium env, vector envs, the DQN agent and trainer, evaluation, the matrix, reports, video, ship and export.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["dog-train = dog_learning.train:main", "dog-eval = dog_learning.evaluate:main", "dog-report = dog_learning.report:main", "dog-video = dog_learning.video:main", "dog-export = dog_learning.export:main", "dqn_train = dog_learning.train_node:main"]},
)
