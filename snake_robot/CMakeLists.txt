cmake_minimum_required(VERSION 3.16)
project(snake_robot NONE)
find_package(ament_cmake REQUIRED)
ament_package()
