cmake_minimum_required(VERSION 3.8)
project(touchsdf_msgs)

find_package(ament_cmake REQUIRED)
find_package(ament_cmake_python REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(shape_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TactileContact.msg"
  "msg/LocalSurface.msg"
  "msg/ObjectInfo.msg"
  "msg/Reconstruction.msg"
  "msg/PlacementEstimate.msg"
  "srv/Touch.srv"
  "srv/LoadObject.srv"
  "srv/Reconstruct.srv"
  "srv/SuggestTouch.srv"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs sensor_msgs shape_msgs
)

# numpy conversions for these interfaces (Image, PointCloud2, Mesh, Pose), in the spirit of sensor_msgs_py.
ament_python_install_package(touchsdf_msgs_py)

# the Fast DDS profile every node loads (node_main.py says why)
install(FILES config/fastdds_services.xml DESTINATION share/${PROJECT_NAME}/config)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
