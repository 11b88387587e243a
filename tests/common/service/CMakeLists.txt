# Unit tests of common/service's security (CURVE, ZAP) and monitoring (Prometheus, HTTP) pieces.
find_package(CURL REQUIRED)  # the HTTP client of the scrape tests (Debian's libcurl4-openssl-dev)
avdrl_add_test(service_security_test SOURCES security_test.cc DEPS avdrl_service)
avdrl_add_test(service_metrics_http_test SOURCES metrics_http_test.cc DEPS avdrl_service CURL::libcurl)
avdrl_add_test(service_metrics_test SOURCES service_metrics_test.cc DEPS avdrl_service CURL::libcurl)
avdrl_add_test(service_log_limiter_test SOURCES log_limiter_test.cc DEPS avdrl_service)
avdrl_add_test(service_chunk_codec_test SOURCES chunk_codec_test.cc DEPS avdrl_chunk_codec avdrl_service)
