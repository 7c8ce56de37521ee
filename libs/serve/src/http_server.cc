#include "carf/serve/http_server.h"

#include <chrono>
#include <cmath>
#include <map>
#include <mutex>

#include <nlohmann/json.hpp>

#include "carf/core/error.h"
#include "carf/core/log.h"

// Last: it defines macros that Eigen's headers must not see.
#include <httplib.h>

namespace carf::serve {

namespace {

using nlohmann::json;

void SendError(httplib::Response& res, int status, const std::string& message) {
  res.status = status;
  res.set_content(json{{"error", message}}.dump(), "application/json");
}

// A parameter from the query string or a POST form; "" when absent.
std::string Param(const httplib::Request& req, const char* name) {
  return req.has_param(name) ? req.get_param_value(name) : std::string();
}

// Text over the limit: 413, not 400.
struct TooLarge : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::string Text(const httplib::Request& req) {
  std::string text = Param(req, "text");
  if (text.size() > kMaxTextBytes) throw TooLarge(fmt::format("text is {} bytes; at most {}", text.size(), kMaxTextBytes));
  return text;
}

double Number(const httplib::Request& req, const char* name, double fallback) {
  const std::string v = Param(req, name);
  if (v.empty()) return fallback;
  size_t used = 0;
  double x = 0;
  try {
    x = std::stod(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != v.size() || !std::isfinite(x)) ThrowInput("'{}' is not a number: {}", name, v.substr(0, 40));
  return x;
}

int Integer(const httplib::Request& req, const char* name, int fallback) {
  const double x = Number(req, name, fallback);
  if (x != std::floor(x) || std::abs(x) > 1e6) ThrowInput("'{}' is not an integer", name);
  return static_cast<int>(x);
}

size_t ViewOf(const SceneService& s, const httplib::Request& req) {
  const std::string v = Param(req, "view");
  if (v.empty()) ThrowInput("give 'view' (an index or an image name; /api/views lists them)");
  const std::optional<size_t> i = s.FindView(v);
  if (!i) ThrowInput("no view '{}' (/api/views lists them)", v.substr(0, 80));
  return *i;
}

json AnswerJson(const QueryAnswer& a) {
  json views = json::array();
  for (const ViewAnswer& v : a.views) {
    views.push_back({{"index", v.index}, {"name", v.name}, {"area", v.area}, {"max_logit", v.max_logit}});
  }
  return {{"text", a.text}, {"trained_id", a.trained_id}, {"ms", a.ms}, {"cached", a.cached},
          {"selected", a.selected}, {"views", views}};
}

}  // namespace

// One bucket per client address: `rate` tokens a second, at most `rate` held.
struct HttpServer::Limiter {
  std::mutex mu;
  std::map<std::string, std::pair<double, std::chrono::steady_clock::time_point>> buckets;
  bool Allow(const std::string& client, int rate) {
    std::lock_guard<std::mutex> lock(mu);
    const auto now = std::chrono::steady_clock::now();
    if (buckets.size() >= 4096 && !buckets.count(client)) buckets.clear();  // bounded memory under many clients
    auto [it, fresh] = buckets.try_emplace(client, static_cast<double>(rate), now);
    auto& [tokens, last] = it->second;
    if (!fresh) tokens = std::min<double>(rate, tokens + rate * std::chrono::duration<double>(now - last).count());
    last = now;
    if (tokens < 1) return false;
    tokens -= 1;
    return true;
  }
};

HttpServer::HttpServer(SceneService& service, ServeLimits limits)
    : service_(service), limits_(limits), server_(std::make_unique<httplib::Server>()),
      limiter_(std::make_unique<Limiter>()) {
  Routes();
}

HttpServer::~HttpServer() { Stop(); }

void HttpServer::Routes() {
  httplib::Server& s = *server_;
  s.set_payload_max_length(limits_.max_body_bytes);
  s.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    if (req.path.rfind("/api/", 0) == 0 && !limiter_->Allow(req.remote_addr, limits_.requests_per_second)) {
      SendError(res, 429, "too many requests; slow down");
      return httplib::Server::HandlerResponse::Handled;
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });
  s.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
    try {
      std::rethrow_exception(ep);
    } catch (const TooLarge& e) {
      SendError(res, 413, e.what());
    } catch (const InputError& e) {
      SendError(res, 400, e.what());
    } catch (const std::exception& e) {
      log::Warn("serve: {}", e.what());
      SendError(res, 500, e.what());
    } catch (...) {
      SendError(res, 500, "unknown failure");
    }
  });
  s.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;  // a handler's own error
    SendError(res, res.status, res.status == 404 ? "no such endpoint: " + req.path.substr(0, 80) : "request refused");
  });
  s.Get("/", [](const httplib::Request&, httplib::Response& res) { res.set_content(PageHtml(), "text/html; charset=utf-8"); });
  s.Get("/api/views", [this](const httplib::Request&, httplib::Response& res) {
    json views = json::array();
    for (const ViewInfo& v : service_.views()) {
      views.push_back({{"index", v.index}, {"name", v.name}, {"split", v.test ? "test" : "train"}, {"width", v.width},
                       {"height", v.height}, {"truth", v.truth}});
    }
    res.set_content(json{{"views", views}}.dump(), "application/json");
  });
  auto query = [this](const httplib::Request& req, httplib::Response& res) {
    if (!req.has_param("text")) ThrowInput("give 'text'");
    res.set_content(AnswerJson(service_.Query(Text(req))).dump(), "application/json");
  };
  s.Get("/api/query", query);
  s.Post("/api/query", query);
  s.Get("/api/view.png", [this](const httplib::Request& req, httplib::Response& res) {
    const size_t view = ViewOf(service_, req);
    const std::string kind_name = req.has_param("kind") ? Param(req, "kind") : std::string("overlay");
    const std::optional<ViewKind> kind = ParseViewKind(kind_name);
    if (!kind) ThrowInput("unknown kind '{}' (photo, overlay, heat, mask, truth)", kind_name.substr(0, 40));
    res.set_content(service_.ViewPng(Text(req), view, *kind, Integer(req, "divisor", 1)), "image/png");
  });
  s.Get("/api/render", [this](const httplib::Request& req, httplib::Response& res) {
    OrbitPose pose;
    pose.azimuth_deg = Number(req, "az", pose.azimuth_deg);
    pose.elevation_deg = Number(req, "el", pose.elevation_deg);
    pose.zoom = Number(req, "zoom", pose.zoom);
    res.set_content(service_.OrbitPng(Text(req), pose, Integer(req, "w", 640), Integer(req, "h", 480)), "image/png");
  });
  s.Get("/api/ply", [this](const httplib::Request& req, httplib::Response& res) {
    if (!req.has_param("text")) ThrowInput("give 'text'");
    res.set_content(service_.SelectionPly(Text(req)), "application/octet-stream");
    res.set_header("Content-Disposition", "attachment; filename=\"selection.ply\"");
  });
}

int HttpServer::Start(const std::string& host, int port) {
  const int bound = port == 0 ? server_->bind_to_any_port(host) : (server_->bind_to_port(host, port) ? port : -1);
  if (bound <= 0) ThrowError("cannot listen on {}:{} (in use, or not an address of this machine)", host, port);
  thread_ = std::thread([this] { server_->listen_after_bind(); });
  return bound;
}

void HttpServer::Stop() {
  if (server_) server_->stop();
  if (thread_.joinable()) thread_.join();
}

}  // namespace carf::serve
