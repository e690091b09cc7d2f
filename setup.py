from glob import glob

from setuptools import find_packages, setup

package_name = "pso_ik_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.urdf")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/rviz", glob("rviz/*.rviz")),
    ],
    python_requires=">=3.10",
    # toppra (and its scipy): trajectory timing, imported only inside core/timing.py;
    # numba: the compiled kernels of core/kernels/ (every hot loop)
    install_requires=["setuptools", "numpy", "PyYAML", "matplotlib", "tqdm", "toppra>=0.6.10",
                      "numba>=0.60"],
    extras_require={
        "test": ["pytest"],
        # pso_ik_viewer (pso_ik_ros/viewer.py): the browser viewer and the URDFs it draws
        "viewer": ["viser>=1.0", "yourdfpy>=0.0.56"],
        # test/ros/test_viewer.py drives Debian's chromium (apt) with it
        "viewer-test": ["playwright>=1.40"],
        # pso-ik-bench peers (pso_ik_ros/bench/peers/): the solvers we compare with; versions
        # measured
        "peers": ["pytracik>=0.0.3", "roboticstoolbox-python>=1.5.0", "ikpy>=4.2.1",
                  "pyswarms>=1.3.0",
                  # pso-ik-bench collision: coal, FCL's successor, beside our distance kernel;
                  # 3.0.2 since placo 0.10.2 (pin 3.8.0, cmeel-boost 1.89) pins it there
                  "coal>=3.0.2",
                  # pso-ik-bench dual: whole-body QP kinematics on the 15-DOF tree
                  "placo>=0.10.2"],
    },
    zip_safe=True,
    maintainer="pso_ik_ros developers",
    maintainer_email="pso-ik-ros@example.com",
    description="PSO inverse kinematics and Cartesian paths for redundant 7- and 8-DOF arms "
                "(unit-quaternion objective), with a ROS 2 node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "pso-ik-bench = pso_ik_ros.bench.cli:main",
            "pso-ik-urdf = pso_ik_ros.urdf_cli:main",
            "pso-ik-collision-matrix = pso_ik_ros.collision_cli:main",
            "pso_ik_node = pso_ik_ros.node:main",
            "pso_ik_demo = pso_ik_ros.demo:main",
            "mock_joint_trajectory_controller = pso_ik_ros.mock_controller:main",
            "pso-ik-stress = pso_ik_ros.bench.stress:main",
            "pso-ik-latency = pso_ik_ros.bench.latency:main",
            "pso_ik_viewer = pso_ik_ros.viewer:main",
        ],
    },
)
