#include "cinepilot/runtime/systemd_notify.hpp"

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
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

}  // namespace
}  // namespace cinepilot::runtime
