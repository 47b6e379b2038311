#include "cinepilot/runtime/systemd_notify.hpp"

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <limits>
#include <optional>
#include <string>

#include <gtest/gtest.h>

namespace cinepilot::runtime {
namespace {

// Receives one datagram (or "" on timeout).
std::string receive(int fd) {
  char buf[512] = {};
  const ssize_t n = recv(fd, buf, sizeof(buf) - 1, 0);
  return n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string();
}

TEST(SystemdNotify, NoSocketMeansNoOp) {
  unsetenv("NOTIFY_SOCKET");
  unsetenv("WATCHDOG_USEC");
  unsetenv("WATCHDOG_PID");
  EXPECT_FALSE(runningUnderSystemd());
  EXPECT_FALSE(notifyReady());
  EXPECT_FALSE(notifyWatchdog());
  EXPECT_FALSE(notifyStatus("hello"));
  EXPECT_FALSE(notifyStopping());
  EXPECT_FALSE(watchdogInterval().has_value());
}

// Plays systemd: binds a datagram socket, points NOTIFY_SOCKET at it and checks the messages.
TEST(SystemdNotify, SendsMessagesToNotifySocket) {
  if (!systemdSupportCompiled()) {
    GTEST_SKIP() << "built without libsystemd: notify calls are no-ops";
  }
  const std::string path =
      (std::string(std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp")) +
      "/cinepilot-notify-test-" + std::to_string(getpid());
  const int fd = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(fd, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  ASSERT_LT(path.size(), sizeof(addr.sun_path));
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  unlink(path.c_str());
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  timeval tv{2, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));

  setenv("NOTIFY_SOCKET", path.c_str(), 1);
  EXPECT_TRUE(runningUnderSystemd());
  EXPECT_TRUE(notifyReady());
  EXPECT_EQ(receive(fd), "READY=1");
  EXPECT_TRUE(notifyWatchdog());
  EXPECT_EQ(receive(fd), "WATCHDOG=1");
  EXPECT_TRUE(notifyStatus("t=1.5 s\nplans=3"));
  EXPECT_EQ(receive(fd), "STATUS=t=1.5 s plans=3");  // newline replaced
  EXPECT_TRUE(notifyStopping());
  EXPECT_EQ(receive(fd), "STOPPING=1");

  // sd_watchdog_enabled reads WATCHDOG_USEC (and WATCHDOG_PID, which must be our pid).
  setenv("WATCHDOG_USEC", "2500000", 1);
  setenv("WATCHDOG_PID", std::to_string(getpid()).c_str(), 1);
  const auto interval = watchdogInterval();
  ASSERT_TRUE(interval.has_value());
  EXPECT_DOUBLE_EQ(*interval, 2.5);
  setenv("WATCHDOG_PID", std::to_string(getpid() + 1).c_str(), 1);  // meant for another pid
  EXPECT_FALSE(watchdogInterval().has_value());

  unsetenv("NOTIFY_SOCKET");
  unsetenv("WATCHDOG_USEC");
  unsetenv("WATCHDOG_PID");
  close(fd);
  unlink(path.c_str());
}

TEST(StageHeartbeats, NeverBeatOrOldIsStale) {
  StageHeartbeats hb({"camera", "planner"});
  EXPECT_EQ(hb.size(), 2u);
  EXPECT_EQ(hb.firstStale(0.0, 1.0), std::optional<std::size_t>(0));  // nobody beat yet
  hb.beat(0, 10.0);
  EXPECT_EQ(hb.firstStale(10.5, 1.0), std::optional<std::size_t>(1));
  hb.beat(1, 10.2);
  EXPECT_FALSE(hb.firstStale(10.9, 1.0).has_value());
  EXPECT_EQ(hb.firstStale(11.1, 1.0), std::optional<std::size_t>(0));  // camera 1.1 s old
  hb.beat(7, 11.0);                                                     // ignored
  hb.beat(0, std::numeric_limits<double>::quiet_NaN());                 // ignored
  EXPECT_DOUBLE_EQ(*hb.lastBeat(0), 10.0);
  EXPECT_FALSE(hb.lastBeat(9).has_value());
  EXPECT_EQ(hb.name(1), "planner");
  EXPECT_EQ(hb.name(5), "?");
  StageHeartbeats none({});
  EXPECT_FALSE(none.firstStale(0.0, 1.0).has_value());
}

TEST(WatchdogPinger, PingsAtHalfIntervalOnlyWhileAllStagesAlive) {
  StageHeartbeats hb({"lidar", "control"});
  int pings = 0;
  WatchdogPinger pinger(hb, 2.0, 1.0, [&] { ++pings; return true; });
  ASSERT_TRUE(pinger.period_s().has_value());
  EXPECT_DOUBLE_EQ(*pinger.period_s(), 1.0);
  EXPECT_EQ(pinger.poll(0.0), WatchdogPinger::Poll::kWithheld);  // stages never beat
  EXPECT_EQ(pinger.lastStaleStage(), std::optional<std::size_t>(0));
  hb.beat(0, 0.1);
  hb.beat(1, 0.1);
  EXPECT_EQ(pinger.poll(0.2), WatchdogPinger::Poll::kPinged);
  EXPECT_EQ(pinger.poll(0.7), WatchdogPinger::Poll::kNotDue);
  hb.beat(0, 1.1);
  hb.beat(1, 1.1);
  EXPECT_EQ(pinger.poll(1.2), WatchdogPinger::Poll::kPinged);
  hb.beat(0, 2.1);  // control stops beating after 1.1
  EXPECT_EQ(pinger.poll(2.3), WatchdogPinger::Poll::kWithheld);
  EXPECT_EQ(pinger.lastStaleStage(), std::optional<std::size_t>(1));
  EXPECT_EQ(pings, 2);
  WatchdogPinger disabled(hb, std::nullopt, 1.0, [&] { ++pings; return true; });
  EXPECT_EQ(disabled.poll(5.0), WatchdogPinger::Poll::kDisabled);
  EXPECT_EQ(pings, 2);
}

}  // namespace
}  // namespace cinepilot::runtime
