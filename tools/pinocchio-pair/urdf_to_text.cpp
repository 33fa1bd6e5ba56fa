// Pinocchio's URDF parser, as its generic-x86-64 library was built: reads a URDF and writes
// the model as a text archive for pair.cpp, which is compiled for this CPU and so must not
// share Eigen objects with the library (their alignment differs).
#include <pinocchio/parsers/urdf.hpp>
#include <pinocchio/serialization.hpp>

#include <cstdio>
#include <exception>

int main(int argc, char **argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s ROBOT.urdf MODEL.txt\n", argv[0]);
    return 2;
  }
  try {
    pinocchio::Model model;
    pinocchio::urdf::buildModel(argv[1], model);
    model.saveToText(argv[2]);
  } catch (const std::exception &e) {
    std::fprintf(stderr, "%s: Pinocchio cannot load it: %s\n", argv[1], e.what());
    return 2;
  }
  return 0;
}
