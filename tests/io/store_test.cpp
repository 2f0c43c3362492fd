// Store::write_together: the writes inside it are kept together (one commit) or not at all.
#include "smarttaxi/store.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {
namespace {

namespace fs = std::filesystem;

RunRecord record(const std::string& name) {
  RunRecord r;
  r.name = name;
  r.kind = "sweep";
  r.group_name = "g";
  r.algo = "sarsa";
  r.seed = "0";
  r.config_toml = "x = 1\n";
  return r;
}

StoreRows one_episode(std::int64_t episode) {
  StoreRows rows;
  EpisodeRow e;
  e.episode = episode;
  e.ret = -3;
  e.steps = 4;
  rows.add(e);
  return rows;
}

TEST(StoreWriteTogether, KeepsEveryWriteOrNone) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("st-store-together-{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  {
    Store store(dir / "s.db");
    // Two runs begun and one finished, in one commit: all there.
    store.write_together([&] {
      const std::int64_t a = store.begin_run(record("a"));
      (void)store.begin_run(record("b"));
      store.finish_run(a, "finished", 0.5, "{}", one_episode(7));
    });
    ASSERT_TRUE(store.find_run("a").has_value());
    ASSERT_TRUE(store.find_run("b").has_value());
    EXPECT_EQ(store.find_run("a")->status, "finished");
    EXPECT_EQ(store.find_run("b")->status, "running");
    ASSERT_EQ(store.episodes(store.find_run("a")->id).size(), 1U);
    EXPECT_EQ(store.episodes(store.find_run("a")->id)[0].episode, 7);
    // A write that throws (a run already finished) undoes the others of its group.
    EXPECT_THROW(store.write_together([&] {
      const std::int64_t c = store.begin_run(record("c"));
      store.set_status(store.find_run("b")->id, "failed");
      store.finish_run(c, "finished", 0.5, "{}", one_episode(1));
      (void)store.begin_run(record("a"));  // finished already: refused
    }),
                 Error);
    EXPECT_FALSE(store.find_run("c").has_value());
    EXPECT_EQ(store.find_run("b")->status, "running");
    // So does an exception of the caller's; and the store takes single writes after either.
    EXPECT_THROW(store.write_together([&] {
      (void)store.begin_run(record("d"));
      throw std::runtime_error("stop");
    }),
                 std::runtime_error);
    EXPECT_FALSE(store.find_run("d").has_value());
    const std::int64_t e = store.begin_run(record("e"));
    store.finish_run(e, "finished", 0.1, "{}", one_episode(2));
    EXPECT_EQ(store.find_run("e")->status, "finished");
    EXPECT_EQ(store.list_runs("g").size(), 3U);
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace smarttaxi
