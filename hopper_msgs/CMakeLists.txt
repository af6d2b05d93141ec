cmake_minimum_required(VERSION 3.16)
project(hopper_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(rcl_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ServoState.msg"
  "msg/ServoStates.msg"
  "msg/ServoCommand.msg"
  "msg/ServoCommands.msg"
  "msg/BoardState.msg"
  "msg/SolarState.msg"
  "msg/EnergyBudget.msg"
  "msg/ErrorCode.msg"
  "msg/HopperState.msg"
  "msg/TakeoffReport.msg"
  "msg/TeleopCommand.msg"
  "msg/Authenticator.msg"
  "srv/Charge.srv"
  "srv/Release.srv"
  "srv/Abort.srv"
  "srv/Discharge.srv"
  "srv/SelfRight.srv"
  "srv/Steer.srv"
  "srv/Reset.srv"
  "srv/SetServoTorque.srv"
  "srv/ClearServoErrors.srv"
  "srv/SetBoardOutputs.srv"
  "srv/Hibernate.srv"
  "srv/SetLiveParameters.srv"
  "action/Hop.action"
  DEPENDENCIES builtin_interfaces rcl_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
