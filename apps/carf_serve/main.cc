// carf_serve: a local web page that answers typed phrases over a trained
// workspace: masks on every view, a free orbit camera with the selection
// highlighted, downloads (docs/serve.md).
#include <pthread.h>
#include <signal.h>

#include <iostream>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "carf/core/app.h"
#include "carf/core/error.h"
#include "carf/core/log.h"
#include "carf/serve/http_server.h"
#include "carf/serve/scene_service.h"
#include "carf/splat/device_raster.h"

namespace {

bool IsLoopback(const std::string& host) { return host == "127.0.0.1" || host == "localhost" || host == "::1"; }

}  // namespace

int main(int argc, char** argv) {
  return carf::RunApp("carf_serve", [&]() -> int {
    CLI::App app{"Serve a trained workspace as a web page: type a phrase, see its mask on every view and its "
                 "Gaussians from a free camera; JSON endpoints for scripts (docs/serve.md)."};
    carf::CommonFlags common;
    std::string workspace, host = "127.0.0.1", device = "auto", text_model;
    int port = 8080;
    app.add_option("-w,--workspace", workspace, "Workspace with a trained field")->required();
    app.add_option("--host", host, "Address to listen on (anything but loopback is reachable by others)")->capture_default_str();
    app.add_option("--port", port, "Port (0: any free one, printed)")->check(CLI::Range(0, 65535))->capture_default_str();
    app.add_option("--device", device, "Renders of the free camera: cpu, cuda or auto")
        ->check(CLI::IsMember({"auto", "cpu", "cuda"}))
        ->capture_default_str();
    app.add_option("--text-model", text_model, "Text model folder (must be the one the field was trained with)");
    common.Add(app);
    int exit_code = 0;
    if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
    common.Apply();
    const carf::splat::RasterDevice resolved = carf::splat::ResolveRasterDevice(device);
    if (!IsLoopback(host)) {
      carf::log::Warn("listening on {}: the page has no authentication; anyone who reaches this address can query the scene",
                      host);
    }
    std::unique_ptr<carf::serve::SceneService> service = carf::serve::SceneService::Load(workspace, text_model);
    service->set_device(resolved);
    // SIGINT / SIGTERM end the server from a thread of their own (sigwait): no work in a signal handler.
    sigset_t stop_signals;
    sigemptyset(&stop_signals);
    sigaddset(&stop_signals, SIGINT);
    sigaddset(&stop_signals, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
    carf::serve::HttpServer server(*service);
    const int bound = server.Start(host, port);
    std::cout << fmt::format("carf_serve: http://{}:{}/ ({} views; Ctrl-C stops)", host, bound, service->views().size())
              << std::endl;
    int signal_number = 0;
    sigwait(&stop_signals, &signal_number);
    server.Stop();
    carf::log::Info("stopped ({})", signal_number == SIGINT ? "SIGINT" : "SIGTERM");
    return 0;
  });
}
