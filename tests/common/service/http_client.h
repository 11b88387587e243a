// A small HTTP GET for tests (libcurl), and a parser of Prometheus' text format.
#ifndef AVDRL_TESTS_COMMON_SERVICE_HTTP_CLIENT_H_
#define AVDRL_TESTS_COMMON_SERVICE_HTTP_CLIENT_H_

#include <curl/curl.h>

#include <cstdlib>
#include <map>
#include <optional>
#include <sstream>
#include <string>

namespace avdrl::testing {

struct HttpResponse {
  long code = 0;          // 0: no response (connection refused, timeout)
  std::string body;
  std::string error;      // libcurl's message when code == 0
};

// GET `url` with a bounded total time.
inline HttpResponse HttpGet(const std::string& url, long timeout_ms = 3000) {
  static const bool init = [] { return curl_global_init(CURL_GLOBAL_DEFAULT) == CURLE_OK; }();
  HttpResponse r;
  if (!init) {
    r.error = "curl_global_init failed";
    return r;
  }
  CURL* curl = curl_easy_init();
  if (curl == nullptr) {
    r.error = "curl_easy_init failed";
    return r;
  }
  auto write = +[](char* data, size_t size, size_t n, void* out) -> size_t {
    static_cast<std::string*>(out)->append(data, size * n);
    return size * n;
  };
  curl_easy_setopt(curl, CURLOPT_URL, url.c_str());
  curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, write);
  curl_easy_setopt(curl, CURLOPT_WRITEDATA, &r.body);
  curl_easy_setopt(curl, CURLOPT_TIMEOUT_MS, timeout_ms);
  curl_easy_setopt(curl, CURLOPT_NOSIGNAL, 1L);
  curl_easy_setopt(curl, CURLOPT_NOPROXY, "*");
  const CURLcode rc = curl_easy_perform(curl);
  if (rc == CURLE_OK) {
    curl_easy_getinfo(curl, CURLINFO_RESPONSE_CODE, &r.code);
  } else {
    r.error = curl_easy_strerror(rc);
  }
  curl_easy_cleanup(curl);
  return r;
}

// Samples of a Prometheus text exposition: "name{labels}" (as written) -> value. Comments skipped.
inline std::map<std::string, double> ParsePrometheus(const std::string& text) {
  std::map<std::string, double> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const size_t close = line.rfind('}');
    const size_t space = line.find(' ', close == std::string::npos ? 0 : close);
    if (space == std::string::npos) continue;
    out[line.substr(0, space)] = std::strtod(line.c_str() + space + 1, nullptr);
  }
  return out;
}

// The value of `sample` ("name" or "name{l=\"v\"}", labels as the server writes them), if present.
inline std::optional<double> Sample(const std::map<std::string, double>& samples, const std::string& key) {
  auto it = samples.find(key);
  if (it == samples.end()) return std::nullopt;
  return it->second;
}

// The metric names (without labels) in a parsed exposition.
inline std::map<std::string, int> MetricNames(const std::map<std::string, double>& samples) {
  std::map<std::string, int> names;
  for (const auto& [k, v] : samples) ++names[k.substr(0, k.find('{'))];
  return names;
}

}  // namespace avdrl::testing

#endif  // AVDRL_TESTS_COMMON_SERVICE_HTTP_CLIENT_H_
