// pickcelld: the cell service. Reads one configuration file, opens the camera, serves the
// register map to the PLC over Modbus/TCP and runs pick cycles until SIGTERM or SIGINT
// (src/service/daemon.hpp).
#include <string>
#include <vector>

#include "service/daemon.hpp"

int main(int argc, char** argv) {
  return pickcell::service::runDaemon(std::vector<std::string>(argv + 1, argv + argc),
                                      PICKCELL_VERSION);
}
