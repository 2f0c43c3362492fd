// RunWriter's log tails: between durable checkpoints the rows a checkpoint counts stay out of the
// logs, in checkpoint.bin.part with it; a run resumed from the files as a kill leaves them (the
// writer's memory lost) appends them and ends with the logs of an uninterrupted run, and a
// damaged tail makes the resume take checkpoint.bin instead.
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/run_folder.hpp"
#include "smarttaxi/session.hpp"
#include "support/scratch.hpp"

namespace smarttaxi::test {
namespace {

namespace fs = std::filesystem;

RunConfig config() {
  RunConfig c;
  const Preset p = tuned_preset("q-learning");
  c.agent = p.agent;
  c.train = p.train;
  c.train.episodes = 700;
  c.train.env_seed = 11;
  c.checkpoint_every = 100;
  return c;
}

struct Logs {
  std::string metrics, trips;
};

// Trains `session` to its end in `writer`'s folder, as `train` does: a final durable checkpoint,
// then the logs finished.
Logs finish(TrainingSession& session, RunWriter& writer) {
  writer.train(session, session.config().train.episodes);
  writer.checkpoint(session, true);
  writer.finish();
  return {read_file(writer.metrics_path()), read_file(writer.trips_path())};
}

// Copies the run folder's files as they are now (what a SIGKILL of the writer would leave).
void copy_folder(const fs::path& from, const fs::path& to) {
  fs::create_directories(to);
  for (const auto& e : fs::directory_iterator(from)) fs::copy_file(e.path(), to / e.path().filename());
}

std::int64_t count_lines(const std::string& text) {
  std::int64_t n = 0;
  for (char ch : text) n += ch == '\n' ? 1 : 0;
  return n;
}

// Trains config() in `dir`/run for 300 episodes, with checkpoints at 100 (the first: durable),
// 200 and 300 (in checkpoint.bin.part: well within kDurableEvery); copies the folder to
// `dir`/killed, then trains the run to its end. Returns its logs.
Logs train_and_copy_at_300(const fs::path& dir) {
  TrainingSession session(config());
  fs::create_directories(dir / "run");
  RunWriter writer = RunWriter::start(dir / "run");
  EXPECT_EQ(writer.train(session, 300), 300);
  copy_folder(dir / "run", dir / "killed");
  return finish(session, writer);
}

// Resumes the run in `dir`, expecting it to continue after `episodes`, and trains it to its end:
// its logs are `reference`. The resume's note for the user is empty, or holds each of `note`.
void expect_resumed_run_ends_as(const fs::path& dir, std::int64_t episodes, const Logs& reference,
                                const std::vector<std::string>& note = {}) {
  std::optional<ResumedRun> resumed = resume_run(dir, config());
  ASSERT_TRUE(resumed.has_value());
  EXPECT_EQ(resumed->session.episodes_done(), episodes);
  if (note.empty()) {
    EXPECT_EQ(resumed->note, "");
  } else {
    for (const std::string& n : note) EXPECT_NE(resumed->note.find(n), std::string::npos) << resumed->note;
  }
  const Logs after = finish(resumed->session, resumed->writer);
  EXPECT_EQ(after.metrics, reference.metrics);
  EXPECT_EQ(after.trips, reference.trips);
}

// MetricsRowWriter keeps the text of the last epsilon and alpha: one writer's rows over many
// episodes (epsilon and alpha changing back and forth, returns that are not whole numbers,
// greedy values and none) equal the rows of fresh writers, which keep nothing yet.
TEST(MetricsRows, AWriterThatKeepsTextWritesWhatAFreshOneWrites) {
  MetricsRowWriter kept;
  FastRng rng(11);
  for (int i = 0; i < 5000; ++i) {
    EpisodeMetrics m;
    m.rec.episode = i;
    m.rec.steps = 5 + static_cast<int>(rng.below(12));
    m.rec.penalties = static_cast<int>(rng.below(2));
    m.rec.ret = 20.0 - m.rec.steps - 10.0 * m.rec.penalties + (rng.below(50) == 0 ? 0.25 : 0.0);
    m.rec.success = rng.below(8) != 0;
    m.rec.truncated = !m.rec.success && rng.below(2) == 0;
    m.rec.epsilon = rng.below(4) == 0 ? 0.1 : 0.01;
    m.rec.alpha = rng.below(32) == 0 ? 0.5 : 0.1;
    m.rec.start = rng.below(500);
    m.fare = 300 + 70 * static_cast<Cents>(rng.below(8));
    m.cost = 5 * m.rec.steps;
    m.weather = static_cast<int>(rng.below(4)) - 1;
    if (rng.below(16) == 0) m.greedy_exact = 7.93;
    char a[MetricsRowWriter::kRowRoom], b[MetricsRowWriter::kRowRoom];
    MetricsRowWriter fresh;
    const std::string_view got(a, static_cast<std::size_t>(kept.write(a, m) - a));
    const std::string_view want(b, static_cast<std::size_t>(fresh.write(b, m) - b));
    ASSERT_EQ(got, want) << i;
  }
}

TEST(RunWriterTails, AResumeFromTheSlotAppendsTheRowsTheLogsHadNotGot) {
  const ScratchDir scratch("smarttaxi-tails");
  const Logs reference = train_and_copy_at_300(scratch.path());
  ASSERT_EQ(count_lines(reference.metrics), 701);

  // The logs on disk lag behind the checkpoint: the rows since the durable one are in the slot.
  const fs::path killed = scratch.path() / "killed";
  EXPECT_LT(count_lines(read_file(killed / "metrics.csv.part")), 301);
  expect_resumed_run_ends_as(killed, 300, reference);
}

TEST(RunWriterTails, ADamagedTailMakesTheResumeTakeTheDurableCheckpoint) {
  const ScratchDir scratch("smarttaxi-tails");
  const Logs reference = train_and_copy_at_300(scratch.path());

  // A byte of the first metrics row kept in the slot flipped: its rows cannot be trusted, and
  // the logs do not hold them.
  const fs::path killed = scratch.path() / "killed";
  std::string slot = read_file(killed / "checkpoint.bin.part");
  ASSERT_GT(slot.size(), 200U);
  slot[128] = static_cast<char>(slot[128] ^ 0x20);
  write_file_atomic(killed / "checkpoint.bin.part", slot);
  // Said, not silent: the user learns that 200 episodes are trained again.
  expect_resumed_run_ends_as(killed, 100, reference,
                             {"checkpoint.bin.part did not resume", "the run continues from checkpoint.bin at episode 100"});
}

// A value changed inside the rows a checkpoint counts (a flipped digit, an edit) was carried into
// the finished run: the header and the row count still held. The checkpoint's CRC-32 of the
// rows refuses it with one line; the same folder unchanged resumes.
TEST(RunWriterTails, ALogChangedAfterItsCheckpointIsRefused) {
  const ScratchDir scratch("smarttaxi-tails");
  const Logs reference = train_and_copy_at_300(scratch.path());
  const fs::path killed = scratch.path() / "killed";
  const std::string log = read_file(killed / "metrics.csv.part");
  for (const char* name : {"metrics.csv.part", "trips.csv.part"}) {
    SCOPED_TRACE(name);
    const fs::path copy = scratch.path() / (std::string("flipped-") + name);
    copy_folder(killed, copy);
    std::string text = read_file(copy / name);
    const std::size_t at = text.find('\n') + 3;  // a digit of the first row
    ASSERT_LT(at, text.size());
    text[at] = text[at] == '7' ? '8' : '7';
    write_file_atomic(copy / name, text);
    try {
      (void)resume_run(copy, config());
      ADD_FAILURE() << "resumed a changed log";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("changed after the checkpoint"), std::string::npos) << e.what();
    }
  }
  expect_resumed_run_ends_as(killed, 300, reference);
}

}  // namespace
}  // namespace smarttaxi::test
