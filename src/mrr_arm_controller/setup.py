from setuptools import find_packages, setup

package_name = "mrr_arm_controller"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="MRR developers",
    maintainer_email="mrr-dev@example.com",
    description="One real-time loop for the arm: joint drivers, DAUJ wrist and door supervisor in one process.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "arm_controller = mrr_arm_controller.arm_controller:main",
        ],
    },
)
