avdrl_add_test(util_csv_test SOURCES csv_test.cc DEPS avdrl_util)
avdrl_add_test(util_files_test SOURCES files_test.cc DEPS avdrl_util)
