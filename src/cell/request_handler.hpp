// What the CellController runs for each request: the pick cycle alone (PickCycle) or the pick
// cycle with the commissioning commands (CellCommands). The controller owns the threads and the
// handshake; a handler only turns one request into one outcome.
#pragma once

#include <chrono>
#include <string>

#include "cell/requests.hpp"

namespace pickcell::cell {

struct CycleOutcome;

class RequestHandler {
 public:
  RequestHandler() = default;
  RequestHandler(const RequestHandler&) = delete;
  RequestHandler& operator=(const RequestHandler&) = delete;
  virtual ~RequestHandler() = default;

  /// Runs one request to completion. Never throws; failures are result codes.
  virtual CycleOutcome run(const PlcRequest& request) = 0;
  /// One grab, for checking that a lost camera is back. True for a usable frame, else false and
  /// the reason in `message` (may be null).
  virtual bool probeCamera(std::chrono::milliseconds timeout, std::string* message) = 0;
  /// Whether picks can be answered (a calibration is active). May change after a request.
  virtual bool hasCalibration() const = 0;
  /// The grab timeout of one request (the controller's hang detection allows for it).
  virtual std::chrono::milliseconds grabTimeout() const = 0;
  /// A short description for the ready status line, e.g. "2 jobs, camera sim".
  virtual std::string readyText() const = 0;
};

}  // namespace pickcell::cell
