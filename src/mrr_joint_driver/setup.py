from glob import glob

from setuptools import find_packages, setup

package_name = "mrr_joint_driver"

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
    description="One rclpy node per MRR joint module, bridging CAN to ROS topics and services.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "joint_driver = mrr_joint_driver.joint_driver_node:main",
            "joint_driver_container = mrr_joint_driver.driver_container:main",
        ],
    },
)
