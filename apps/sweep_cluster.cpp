// A sweep past one machine: the shard of this process, and --submit slurm.
#include "sweep_cluster.hpp"

#include <sys/wait.h>

#include <cctype>
#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <optional>
#include <sstream>
#include <vector>

#include <fmt/format.h>

#include "run_common.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/store.hpp"

namespace smarttaxi::cli {

namespace fs = std::filesystem;

namespace {

// A whole number >= 0 of a Slurm variable, or one error line naming it (atoi would read "x" as 0).
int read_slurm_number(const char* var, const char* value) {
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(value, &end, 10);
  if (*value == '\0' || *end != '\0' || errno != 0 || v < 0 || v > INT_MAX) {
    throw Error(fmt::format("{}='{}' is not a whole number >= 0", var, value));
  }
  return static_cast<int>(v);
}

std::optional<int> slurm_number(const char* var) {
  const char* v = std::getenv(var);
  if (v == nullptr) return std::nullopt;
  return read_slurm_number(var, v);
}

// `s` as one shell word ('...' with ' written '\'').
std::string shell_quote(const std::string& s) {
  if (!s.empty() && s.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-./=:,+@%") ==
                        std::string::npos) {
    return s;
  }
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// This process's arguments (Linux: /proc/self/cmdline), exactly as given.
std::vector<std::string> own_arguments() {
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in.eof() && in.fail()) throw Error("--submit: cannot read this process's command line (/proc/self/cmdline)");
  std::vector<std::string> args;
  std::string cur;
  for (char c : text) {
    if (c == '\0') {
      args.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  if (!cur.empty()) args.push_back(cur);
  if (args.empty()) throw Error("--submit: cannot read this process's command line (/proc/self/cmdline)");
  return args;
}

// The sweep's own flags with those the job script sets itself left out: what each array task runs.
std::vector<std::string> task_arguments(const std::vector<std::string>& argv) {
  static const std::vector<std::string> with_value = {"--submit", "--partition", "--time",  "--max-concurrent", "--shards",
                                                      "--shard",  "--name",      "--out",   "--jobs",           "-j"};
  static const std::vector<std::string> flags = {"--dry-run", "--quiet", "-q"};
  std::size_t k = 1;
  while (k < argv.size() && argv[k] != "sweep") ++k;
  if (k == argv.size()) throw Error("--submit: this process's command line has no 'sweep'");
  std::vector<std::string> out;
  for (std::size_t i = k + 1; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    if (a == "--") {  // positional arguments follow: keep them as they are
      out.insert(out.end(), argv.begin() + static_cast<std::ptrdiff_t>(i), argv.end());
      break;
    }
    bool dropped = false;
    for (const std::string& f : with_value) {
      if (a == f) {
        ++i;  // and its value
        dropped = true;
      } else if (a.rfind(f + "=", 0) == 0 || (f == "-j" && a.size() > 2 && a.rfind("-j", 0) == 0)) {
        dropped = true;
      }
      if (dropped) break;
    }
    for (const std::string& f : flags) dropped = dropped || a == f;
    if (!dropped) out.push_back(a);
  }
  return out;
}

// What a command printed (standard output and error) and its exit status.
struct CommandOutput {
  int status = -1;
  std::string text;
};

CommandOutput run_command(const std::string& command) {
  CommandOutput r;
  std::FILE* p = popen((command + " 2>&1").c_str(), "r");
  if (p == nullptr) throw Error(fmt::format("cannot run '{}': {}", command, std::strerror(errno)));
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.text.append(buf, n);
  const int raw = pclose(p);
  r.status = raw != -1 && WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  return r;
}

std::string first_line(const std::string& text) {
  std::string s = text.substr(0, text.find('\n'));
  return s.empty() ? "(no output)" : s;
}

// The job id sbatch --parsable printed ("1234" or "1234;cluster"), last line of its output.
std::string parse_job_id(const std::string& text) {
  std::istringstream in(text);
  std::string line, last;
  while (std::getline(in, line)) {
    if (!line.empty()) last = line;
  }
  last = last.substr(0, last.find(';'));
  if (last.empty() || last.find_first_not_of("0123456789") != std::string::npos) return {};
  return last;
}

std::string submit_job(const std::string& args) {
  const CommandOutput r = run_command("sbatch --parsable " + args);
  if (r.status == 127) throw Error("sbatch not found: submit from a machine with Slurm's commands (or --dry-run writes the scripts only)");
  if (r.status != 0) throw Error(fmt::format("sbatch {} failed (exit {}): {}", args, r.status, first_line(r.text)));
  std::string id = parse_job_id(r.text);
  if (id.empty()) throw Error(fmt::format("sbatch {} printed no job id: {}", args, first_line(r.text)));
  return id;
}

// A name Slurm shows in squeue: letters, digits, '.', '_' and '-'.
std::string job_name(const std::string& s) {
  std::string out = s;
  for (char& c : out) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '_' && c != '-') c = '_';
  }
  return out;
}

// A path for an #SBATCH --output line: sbatch splits those lines at white space, and '%' starts
// one of its patterns.
std::string sbatch_path(const fs::path& p) {
  const std::string s = p.string();
  if (s.find_first_of(" \t\n\"'\\") != std::string::npos) {
    throw Error(fmt::format("--submit: the sweep's folder '{}' has a space or quote, which #SBATCH lines cannot take: give --out "
                            "a plain path",
                            s));
  }
  std::string out;
  for (char c : s) out += c == '%' ? std::string("%%") : std::string(1, c);
  return out;
}

// The earlier submission of this sweep (dir/slurm/jobs.tsv's last line): array and merge job ids.
std::optional<std::pair<std::string, std::string>> last_submission(const fs::path& jobs_file) {
  std::error_code ec;
  if (!fs::exists(jobs_file, ec)) return std::nullopt;
  std::istringstream in(read_file(jobs_file));
  std::string line, last;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] != '#') last = line;
  }
  std::istringstream fields(last);
  std::string when, array, merge;
  if (!(fields >> when >> array >> merge)) return std::nullopt;
  return std::make_pair(array, merge);
}

// Refuses a submission while tasks of the earlier one are still queued (two tasks of one shard
// must never write its store at once); cancels the earlier merge job if it still waits.
void check_earlier_submission(const fs::path& jobs_file) {
  const auto last = last_submission(jobs_file);
  if (!last) return;
  const auto& [array, merge] = *last;
  const CommandOutput q = run_command("squeue -h -o '%F|%i|%T'");
  if (q.status != 0) {
    fmt::print(stderr, "smart-taxi: note: squeue failed ({}): cannot check the earlier submission (jobs {} and {})\n",
               first_line(q.text), array, merge);
    return;
  }
  std::istringstream in(q.text);
  std::string line;
  int tasks = 0;
  std::string merge_state;
  while (std::getline(in, line)) {
    std::istringstream f(line);
    std::string job, id, state;
    if (!std::getline(f, job, '|') || !std::getline(f, id, '|') || !std::getline(f, state)) continue;
    if (id == merge) merge_state = state;
    else if (job == array) ++tasks;
  }
  if (tasks > 0) {
    throw Error(fmt::format("array job {} of this sweep's earlier submission still has {} in the queue: wait for it "
                            "(squeue -j {}) or cancel it (scancel {}), then submit again",
                            array, count_of(tasks, "task"), array, array));
  }
  if (merge_state == "PENDING") {
    const CommandOutput c = run_command("scancel " + merge);
    if (c.status != 0) throw Error(fmt::format("scancel {} (the earlier merge job, still waiting) failed: {}", merge, first_line(c.text)));
    fmt::print("cancelled merge job {} of the earlier submission (it was still waiting; this one brings its own)\n", merge);
  } else if (!merge_state.empty()) {
    throw Error(fmt::format("merge job {} of this sweep's earlier submission is {}: wait for it (squeue -j {}), then submit again",
                            merge, merge_state, merge));
  }
}

bool plain_token(const std::string& s, const char* allowed) {
  return !s.empty() && s.find_first_not_of(allowed) == std::string::npos;
}

}  // namespace

void ClusterFlags::add_to(CLI::App& cmd) {
  cmd.add_option("--shards", shards,
                 "Shards of the sweep: with --submit slurm the array's tasks; in an array task the shard is "
                 "SLURM_ARRAY_TASK_ID (0..N-1); in [1, 10^4]")
      ->check(count_check(1, 10000, "[1, 10^4]"));
  cmd.add_option("--submit", submit,
                 "Submit the sweep to a cluster instead of running it: slurm (an sbatch job array of --shards "
                 "tasks and a merge-and-report job after it; see docs/cluster.md)")
      ->check(CLI::IsMember({"slurm"}));
  cmd.add_option("--partition", partition, "With --submit: the Slurm partition (sbatch --partition)");
  cmd.add_option("--time", time, "With --submit: the time limit of each task (sbatch --time, e.g. 2:00:00)");
  cmd.add_option("--max-concurrent", max_concurrent, "With --submit: at most this many tasks at once (--array=...%K; 0 = no limit), in [0, 10^4]")
      ->check(count_check(0, 10000, "[0, 10^4]"));
  cmd.add_flag("--dry-run", dry_run, "With --submit: write the job scripts, submit nothing");
}

void ClusterFlags::check(const std::string& shard_flag) const {
  if (submit.empty()) {
    const char* flag = !partition.empty() ? "--partition" : !time.empty() ? "--time" : max_concurrent ? "--max-concurrent" : dry_run ? "--dry-run" : nullptr;
    if (flag) throw Error(fmt::format("{} goes with --submit slurm", flag));
    return;
  }
  if (!shard_flag.empty()) throw Error("--submit runs every shard (one array task each): drop --shard");
  if (shards < 1) throw Error("--submit slurm needs --shards N (the number of array tasks)");
  if (!partition.empty() && !plain_token(partition, "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.,-")) {
    throw Error(fmt::format("--partition '{}' is not a partition name (letters, digits, '_', '.', '-'; ',' between names)", partition));
  }
  if (!time.empty() && !plain_token(time, "0123456789:-") && time != "UNLIMITED" && time != "INFINITE") {
    throw Error(fmt::format("--time '{}' is not a Slurm time (minutes, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS)", time));
  }
}

ShardChoice choose_shard(const std::string& text, int shards) {
  ShardChoice c;
  if (!text.empty()) {
    int i = 0, n = 1;
    char slash = 0;
    std::stringstream ss(text);
    if (!(ss >> i >> slash >> n) || slash != '/' || !ss.eof() || n < 1 || i < 0 || i >= n) {
      throw Error(fmt::format("--shard '{}': expected I/N with 0 <= I < N (e.g. 0/4)", text));
    }
    if (shards > 0 && shards != n) throw Error(fmt::format("--shard {} and --shards {} disagree on the number of shards", text, shards));
    return {i, n, true};
  }
  const char* id_text = std::getenv("SLURM_ARRAY_TASK_ID");
  if (id_text == nullptr) {
    if (shards > 0) {
      throw Error(fmt::format("--shards {} runs the shard of a Slurm array task, and SLURM_ARRAY_TASK_ID is not set: submit "
                              "the sweep with --submit slurm, or run one shard here with --shard I/{}",
                              shards, shards));
    }
    return c;
  }
  // A Slurm job array runs the sweep unchanged: task ID I runs shard I.
  const int id = read_slurm_number("SLURM_ARRAY_TASK_ID", id_text);
  const std::optional<int> count = slurm_number("SLURM_ARRAY_TASK_COUNT");
  const std::optional<int> min = slurm_number("SLURM_ARRAY_TASK_MIN");
  const std::optional<int> max = slurm_number("SLURM_ARRAY_TASK_MAX");
  (void)slurm_number("SLURM_ARRAY_TASK_STEP");  // checked as a number; a list's step says nothing (Slurm sets 1)
  auto seen = [&] {
    std::string s = fmt::format("SLURM_ARRAY_TASK_ID={}", id_text);
    if (count) s += fmt::format(" COUNT={}", *count);
    if (min) s += fmt::format(" MIN={}", *min);
    if (max) s += fmt::format(" MAX={}", *max);
    return s;
  };
  int n = shards;
  if (n == 0) {
    if (!count) throw Error(fmt::format("{} without SLURM_ARRAY_TASK_COUNT: give --shards N", seen()));
    n = *count;
    // The shards are the tasks 0..COUNT-1: an array from 1 (--array=1-4) or with gaps
    // (--array=1,3,5,7, whose STEP Slurm sets to 1) would leave shards out or run one twice.
    if (n < 1 || (min && *min != 0) || (max && *max != n - 1)) {
      throw Error(fmt::format("the Slurm array is not the tasks 0..{} ({}): the task ID is the shard index, so submit "
                              "--array=0-{} (or give --shards N for an array that is a part of 0..N-1)",
                              n - 1, seen(), std::max(0, n - 1)));
    }
  } else if ((max && *max >= n) || (count && *count > n)) {
    throw Error(fmt::format("the Slurm array does not fit --shards {} ({}): the task IDs are the shard indices 0..{}", n, seen(), n - 1));
  }
  if (id >= n) {
    throw Error(fmt::format("SLURM_ARRAY_TASK_ID={} does not fit {} shards (expected 0 <= ID < {}; {})", id_text, n, n, seen()));
  }
  return {id, n, true};
}

void submit_sweep(const ClusterFlags& f, const SweepSubmission& s) {
  const fs::path dir = fs::absolute(s.dir).lexically_normal();
  const fs::path slurm = dir / "slurm";
  const fs::path logs = slurm / "logs";
  std::error_code ec;
  fs::create_directories(logs, ec);
  if (ec) throw Error(fmt::format("cannot create '{}': {}", logs.string(), ec.message()));
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw Error(fmt::format("--submit: cannot find this smart-taxi's path (/proc/self/exe): {}", ec.message()));
  const fs::path cwd = fs::current_path();
  const fs::path db = fs::absolute(s.db).lexically_normal();
  const int cpus = s.jobs > 0 ? s.jobs : 1;
  const std::string name = job_name(s.group);
  std::string header;
  if (!f.partition.empty()) header += fmt::format("#SBATCH --partition={}\n", f.partition);
  if (!f.time.empty()) header += fmt::format("#SBATCH --time={}\n", f.time);

  std::string task = shell_quote(exe.string()) + " sweep";
  for (const std::string& a : task_arguments(own_arguments())) task += " " + shell_quote(a);
  task += fmt::format(" --name {} --out {} --shards {} --jobs {} --quiet", shell_quote(s.group), shell_quote(dir.string()),
                      f.shards, cpus);
  const std::string array = fmt::format("0-{}{}", f.shards - 1, f.max_concurrent > 0 ? fmt::format("%{}", f.max_concurrent) : "");
  const std::string sweep_script = fmt::format(
      "#!/bin/bash\n"
      "# Smart Taxi sweep '{group}' ({runs} runs) as a Slurm job array, written by smart-taxi sweep --submit slurm.\n"
      "# Task I runs shard I of {n} into {dir}/shards/shard-I-of-{n}.db: its own store, so no two tasks\n"
      "# ever write one file. A failed or cancelled task: submit the same sweep again (finished runs are\n"
      "# skipped). By hand: sbatch {script}\n"
      "#SBATCH --job-name={name}\n"
      "#SBATCH --array={array}\n"
      "#SBATCH --ntasks=1\n"
      "#SBATCH --cpus-per-task={cpus}\n"
      "#SBATCH --output={logs}/shard-%a-job%A.log\n"
      "{header}"
      "set -euo pipefail\n"
      "cd {cwd}\n"
      "echo \"smart-taxi: array job ${{SLURM_ARRAY_JOB_ID:-?}} task ${{SLURM_ARRAY_TASK_ID:-?}} on $(hostname) at $(date -u +%FT%TZ)\"\n"
      "exec {task}\n",
      fmt::arg("group", s.group), fmt::arg("runs", s.runs), fmt::arg("n", f.shards), fmt::arg("dir", dir.string()),
      fmt::arg("script", (slurm / "sweep.sbatch").string()), fmt::arg("name", name), fmt::arg("array", array),
      fmt::arg("cpus", cpus), fmt::arg("logs", sbatch_path(logs)), fmt::arg("header", header),
      fmt::arg("cwd", shell_quote(cwd.string())), fmt::arg("task", task));
  const std::string q_exe = shell_quote(exe.string());
  const std::string merge_script = fmt::format(
      "#!/bin/bash\n"
      "# Merges the shard stores of Smart Taxi sweep '{group}' into {db} and reports it, written by\n"
      "# smart-taxi sweep --submit slurm. Submitted with --dependency=afterok:<array job>: it starts once\n"
      "# every task succeeded (and is cancelled if one fails: submit the sweep again).\n"
      "#SBATCH --job-name={name}-merge\n"
      "#SBATCH --ntasks=1\n"
      "#SBATCH --cpus-per-task=1\n"
      "#SBATCH --output={logs}/merge-job%j.log\n"
      "{header}"
      "set -euo pipefail\n"
      "cd {cwd}\n"
      "echo \"smart-taxi: merge job ${{SLURM_JOB_ID:-?}} on $(hostname) at $(date -u +%FT%TZ)\"\n"
      "{exe} merge --name {qgroup} --out {qdir} --db {qdb} --expect-runs {runs}\n"
      "exec {exe} report --group {qgroup} --db {qdb} --out {qreport}{plots}\n",
      fmt::arg("group", s.group), fmt::arg("db", db.string()), fmt::arg("name", name), fmt::arg("logs", sbatch_path(logs)),
      fmt::arg("header", header), fmt::arg("cwd", shell_quote(cwd.string())), fmt::arg("exe", q_exe),
      fmt::arg("qgroup", shell_quote(s.group)), fmt::arg("qdir", shell_quote(dir.string())), fmt::arg("qdb", shell_quote(db.string())),
      fmt::arg("runs", s.runs), fmt::arg("qreport", shell_quote((dir / "report").string())),
      fmt::arg("plots", s.no_plots ? " --no-plots" : ""));
  const fs::path sweep_file = slurm / "sweep.sbatch";
  const fs::path merge_file = slurm / "merge.sbatch";
  write_file_atomic(sweep_file, sweep_script);
  write_file_atomic(merge_file, merge_script);
  fs::permissions(sweep_file, fs::perms::owner_exec | fs::perms::group_exec, fs::perm_options::add, ec);
  fs::permissions(merge_file, fs::perms::owner_exec | fs::perms::group_exec, fs::perm_options::add, ec);
  const std::string q_sweep = shell_quote(sweep_file.string());
  const std::string q_merge = shell_quote(merge_file.string());
  const std::string merge_flags = "--kill-on-invalid-dep=yes --dependency=afterok:";
  if (f.dry_run) {
    fmt::print("sweep '{}': {} runs in {} shards; wrote {} and {} (--dry-run: nothing submitted)\n", s.group, s.runs, f.shards,
               sweep_file.string(), merge_file.string());
    fmt::print("submit by hand:\n  jid=$(sbatch --parsable {})\n  sbatch {}$jid {}\n", q_sweep, merge_flags, q_merge);
    return;
  }
  const fs::path jobs_file = slurm / "jobs.tsv";
  check_earlier_submission(jobs_file);
  const std::string array_id = submit_job(q_sweep);
  std::string merge_id;
  try {
    merge_id = submit_job(merge_flags + array_id + " " + q_merge);
  } catch (const Error& e) {
    throw Error(fmt::format("{} (array job {} is submitted: merge by hand once it ends, smart-taxi merge --name {})", e.what(),
                            array_id, s.group));
  }
  {
    std::string jobs;
    if (fs::exists(jobs_file, ec)) jobs = read_file(jobs_file);
    if (jobs.empty()) jobs = "# submitted_at array_job merge_job (smart-taxi sweep --submit slurm)\n";
    jobs += fmt::format("{}\t{}\t{}\n", utc_now(), array_id, merge_id);
    write_file_atomic(jobs_file, jobs);
  }
  fmt::print("sweep '{}': {} runs in {} shards, submitted to Slurm\n", s.group, s.runs, f.shards);
  fmt::print("  array job {}: tasks 0-{}{}, one shard each into {}/shards/\n", array_id, f.shards - 1,
             f.max_concurrent > 0 ? fmt::format(" (at most {} at once)", f.max_concurrent) : "", dir.string());
  fmt::print("  merge job {}: merges them into {} and reports, once every task succeeded (afterok)\n", merge_id, db.string());
  fmt::print("follow:   squeue -j {},{}\n", array_id, merge_id);
  fmt::print("logs:     {}/ (shard-<task>-job{}.log, merge-job{}.log)\n", logs.string(), array_id, merge_id);
  fmt::print("results:  smart-taxi report --group {} --db {} (job {} writes it to {}/report/)\n", shell_quote(s.group), db.string(),
             merge_id, dir.string());
  fmt::print("a task failed or was cancelled: run this same command again; finished runs are skipped\n");
}

}  // namespace smarttaxi::cli
