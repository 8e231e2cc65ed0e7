// The live homing display of ds402-master (master/tools/progress_display.hpp):
// its line layout, and the table it draws in place while a homing runs.

#include <catch2/catch.hpp>
#include <cstdio>
#include <string>

#include "master_rig.hpp"
#include "progress_display.hpp"

using namespace test_master;

TEST_CASE("progress display: one line per axis with phase, position, switch, index, elapsed",
          "[master][cli]") {
  ds402_master::ProgressRow row;
  row.axis = "x";
  row.node = 1;
  row.phase = "waiting";
  CHECK(ds402_master::progress_line(row) ==
        "x      node   1  -                waiting                    switch -    index -    ");
  row.procedure = "touch probe";
  row.phase = "approach";
  row.position_deg = -12.34567;
  row.switch_seen = true;
  row.elapsed = std::chrono::duration<double>(3.25);
  CHECK(ds402_master::progress_line(row) ==
        "x      node   1  touch probe      approach     -12.3457 deg  switch yes  index -        "
        "3.2 s");
}

TEST_CASE("progress display: redrawn in place while homing, log lines above the table",
          "[master][cli][homing]") {
  RigOptions options;
  options.emulated = {1};
  Rig rig(options);
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  char* buffer = nullptr;
  std::size_t size = 0;
  std::FILE* out = open_memstream(&buffer, &size);
  REQUIRE(out != nullptr);
  {
    ds402_master::ProgressDisplay display(*rig.master, {1}, out);
    rig.logger->sinks().push_back(display.log_sink());
    display.start(std::chrono::milliseconds(200));
    master::HomeRequest request;
    request.node = 1;
    REQUIRE(rig.home(request).complete);
    display.stop();
    rig.logger->sinks().pop_back();
  }
  std::fclose(out);
  const std::string text(buffer, size);
  std::free(buffer);
  CHECK_THAT(text, Catch::Contains("\x1b[1A"));  // back up over the one-line table
  CHECK_THAT(text, Catch::Contains("CiA 402 method 3 homing"));
  CHECK_THAT(text, Catch::Contains("switch yes"));
  CHECK_THAT(text, Catch::Contains("index yes"));
  CHECK_THAT(text, Catch::Contains("homing with method 3"));  // a log line, above the table
  // The last table shows how the run ended.
  CHECK(text.rfind("complete ") > text.rfind("homing with method 3"));
}
