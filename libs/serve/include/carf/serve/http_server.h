// carf_serve's HTTP layer (docs/serve.md): the page and the JSON/PNG/PLY
// endpoints over a SceneService, on cpp-httplib. Request values never reach
// the file system; errors are {"error": "..."} with a 4xx status, and an
// unexpected failure inside a handler is a 500 with its message, never a
// crash.
#pragma once

#include <memory>
#include <string>
#include <thread>

#include "carf/serve/scene_service.h"

namespace httplib {
class Server;
}

namespace carf::serve {

struct ServeLimits {
  int requests_per_second = 120;  // per client address, a token bucket of one second's worth (the page asks ~50 at once)
  size_t max_body_bytes = 64 * 1024;
};

class HttpServer {
 public:
  HttpServer(SceneService& service, ServeLimits limits = {});
  ~HttpServer();

  // Binds host:port (port 0: any free port) and serves on a background
  // thread; returns the port. Error when the address cannot be bound.
  int Start(const std::string& host, int port);
  void Stop();

 private:
  struct Limiter;
  void Routes();
  SceneService& service_;
  ServeLimits limits_;
  std::unique_ptr<httplib::Server> server_;
  std::unique_ptr<Limiter> limiter_;
  std::thread thread_;
};

// The page (page.html, embedded at build time).
const std::string& PageHtml();

}  // namespace carf::serve
