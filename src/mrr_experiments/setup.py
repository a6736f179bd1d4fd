from glob import glob

from setuptools import find_packages, setup

package_name = "mrr_experiments"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="MRR developers",
    maintainer_email="mrr-dev@example.com",
    description="Experiments and shared test benches (no ROS): a joint driver against the emulated module firmware and plant on simulated time; friction identification runs.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [],
    },
)
