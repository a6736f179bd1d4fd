from glob import glob

from setuptools import find_packages, setup

package_name = "mrr_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["*.dbc", "*.md", "*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="MRR developers",
    maintainer_email="mrr-dev@example.com",
    description="The mrr command-line tool, graph bring-up, and experiment recording.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "mrr_cli = mrr_bringup.cli:main",
            "selftest_peer = mrr_bringup.selftest_peer:main",
            "recorder = mrr_bringup.recorder_node:main",
            "view = mrr_bringup.view_node:main",
            "robot_description = mrr_bringup.description_node:main",
        ],
    },
)
