cmake_minimum_required(VERSION 3.8)
project(pgde_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Morphology.msg"
  "msg/MorphologyBatch.msg"
  "msg/Evaluation.msg"
  "msg/Generation.msg"
  "msg/GeneratorReport.msg"
  "msg/RunInfo.msg"
  "msg/EvaluatorCapacity.msg"
  "srv/GenerateOffspring.srv"
  "action/EvaluateMorphology.action"
  DEPENDENCIES action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
