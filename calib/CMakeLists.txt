# calib/: the measurement and geometry code below the solvers, one CMake
# library per domain, each linking only what it needs. Imports point one way
# (docs/architecture.md):
#   core  <-  io  <-  camera  <-  spheres
#   core  <-  lidar  <---------'
#   core, camera  <-  cloud
#   core  <-  bag (the ROS bag containers and messages)
# A unit test may reach up the layers (to datasets/ for rendered scenes);
# the libraries themselves never do.
add_subdirectory(core)
add_subdirectory(io)
add_subdirectory(camera)
add_subdirectory(lidar)
add_subdirectory(spheres)
add_subdirectory(cloud)
add_subdirectory(bag)
