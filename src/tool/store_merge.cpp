#include "smarttaxi/store_merge.hpp"

#include <algorithm>
#include <cstdlib>
#include <map>
#include <memory>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"
#include "smarttaxi/run_config_read.hpp"

namespace smarttaxi {

namespace fs = std::filesystem;

bool same_stored_config(const std::string& a, const std::string& b) {
  if (a == b) return true;
  RunConfig x, y;
  try {
    apply_toml(x, a, "the store");
    apply_toml(y, b, "the store");
  } catch (const Error&) {
    return false;
  }
  return to_toml(x) == to_toml(y);
}

std::string stored_toml_without_seeds(const std::string& toml) {
  RunConfig c;
  try {
    apply_toml(c, toml, "the store");
  } catch (const Error&) {
    return "";
  }
  return toml_without_seeds(c);
}

fs::path shard_store_path(const fs::path& sweep_dir, int index, int count) {
  return sweep_dir / "shards" / fmt::format("shard-{}-of-{}.db", index, count);
}

std::optional<std::pair<int, int>> parse_shard_store_name(const std::string& name) {
  // shard-<I>-of-<N>.db, I and N plain decimal numbers with 0 <= I < N.
  const std::string head = "shard-", mid = "-of-", tail = ".db";
  if (name.size() <= head.size() + mid.size() + tail.size() || name.rfind(head, 0) != 0 ||
      name.compare(name.size() - tail.size(), tail.size(), tail) != 0) {
    return std::nullopt;
  }
  const std::string body = name.substr(head.size(), name.size() - head.size() - tail.size());
  const auto m = body.find(mid);
  if (m == std::string::npos) return std::nullopt;
  auto number = [](const std::string& s) -> std::optional<int> {
    if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string::npos) return std::nullopt;
    return std::atoi(s.c_str());
  };
  const auto i = number(body.substr(0, m));
  const auto n = number(body.substr(m + mid.size()));
  if (!i || !n || *n < 1 || *i >= *n) return std::nullopt;
  return std::make_pair(*i, *n);
}

MergeCounts merge_stores(const std::vector<fs::path>& shards, Store& main, const std::function<void()>& on_run) {
  struct Source {
    fs::path path;
    std::unique_ptr<Store> store;
    std::vector<RunRecord> finished;  // in the order the shard started them
  };
  MergeCounts counts;
  std::vector<Source> sources;
  for (const fs::path& p : shards) {
    std::error_code ec;
    if (!fs::is_regular_file(p, ec)) throw Error(fmt::format("no shard store '{}'", p.string()));
    if (fs::equivalent(p, main.path(), ec)) {
      throw Error(fmt::format("'{}' is the main store itself: merge shard stores into another one", p.string()));
    }
    Source s;
    s.path = p;
    s.store = std::make_unique<Store>(p, Store::Access::read);
    std::vector<RunRecord> all = s.store->list_runs();
    std::reverse(all.begin(), all.end());  // list_runs is newest first
    for (RunRecord& r : all) {
      if (r.status == "finished") s.finished.push_back(std::move(r));
      else ++counts.unfinished;
    }
    sources.push_back(std::move(s));
  }
  // The plan, checked whole before anything is written: round-robin over the shards (a sweep
  // deals its runs out to the shards in turn, so this is the sweep's order again).
  struct Planned {
    const Source* source;
    const RunRecord* run;
  };
  std::map<std::string, const Planned*> seen;  // by run name: the first shard's copy
  std::vector<Planned> order;
  for (std::size_t k = 0;; ++k) {
    bool any = false;
    for (const Source& s : sources) {
      if (k < s.finished.size()) {
        order.push_back({&s, &s.finished[k]});
        any = true;
      }
    }
    if (!any) break;
  }
  std::vector<bool> copy(order.size(), false);
  // Per group and label, the settings its runs share (all but the seeds) and a run that has them:
  // shards of two sweeps of one name (100 and 200 episodes) merged into one point before.
  std::map<std::string, std::pair<std::string, std::string>> label_settings;
  std::map<std::string, bool> group_loaded;
  const auto check_label = [&](const RunRecord& r, const std::string& where) {
    if (r.group_name.empty()) return;
    if (!group_loaded[r.group_name]) {
      group_loaded[r.group_name] = true;
      for (const RunRecord& m : main.list_runs(r.group_name)) {
        label_settings.emplace(m.group_name + '\n' + m.label, std::make_pair(stored_toml_without_seeds(m.config_toml), m.name));
      }
    }
    const std::string mine = stored_toml_without_seeds(r.config_toml);
    const auto [it, fresh] = label_settings.emplace(r.group_name + '\n' + r.label, std::make_pair(mine, r.name));
    if (!fresh && it->second.first != mine) {
      throw Error(fmt::format("runs '{}' and '{}' (of '{}') of group '{}' stand for '{}' with different settings, more than "
                              "their seeds: these are not shards of one sweep (give one of them another --name)",
                              it->second.second, r.name, where, r.group_name, r.label));
    }
  };
  for (std::size_t k = 0; k < order.size(); ++k) {
    const Planned& p = order[k];
    const RunRecord& r = *p.run;
    if (const auto it = seen.find(r.name); it != seen.end()) {
      if (!same_stored_config(it->second->run->config_toml, r.config_toml)) {
        throw Error(fmt::format("run '{}' is in '{}' and in '{}' with two different configs: these shards are not of one sweep",
                                r.name, it->second->source->path.string(), p.source->path.string()));
      }
      continue;  // the same run twice (shards of two shard counts): counted as skipped below
    }
    seen.emplace(r.name, &p);
    if (const std::optional<RunRecord> there = main.find_run(r.name); there && there->status == "finished") {
      if (!same_stored_config(there->config_toml, r.config_toml)) {
        throw Error(fmt::format("run '{}' of '{}' is already in the store '{}' with another config: merge into another "
                                "store (--db), or give the sweep another --name",
                                r.name, p.source->path.string(), main.path().string()));
      }
      continue;
    }
    copy[k] = true;
  }
  // The label checks after every run's same-name checks, whose messages say more: which comes
  // first must not depend on the order a shard's workers started its runs (with --jobs 2 two
  // runs start at once, and their ids are in either order).
  for (std::size_t k = 0; k < order.size(); ++k) {
    if (copy[k]) check_label(*order[k].run, order[k].source->path.string());
  }
  for (std::size_t k = 0; k < order.size(); ++k) {
    if (!copy[k]) {
      ++counts.skipped;
    } else {
      const RunRecord& r = *order[k].run;
      Store& from = *order[k].source->store;
      // One transaction (replacing an unfinished run of that name): a merge killed midway leaves
      // each run whole or absent, never "running" with no process or folder behind it.
      StoreRows rows;
      for (const EpisodeRow& e : from.episodes(r.id)) rows.add(e);
      for (const TripRow& t : from.trips(r.id)) rows.add(t);
      main.add_run(r, "finished", r.wall_seconds, r.summary_json, rows);
      ++counts.merged;
    }
    if (on_run) on_run();
  }
  return counts;
}

}  // namespace smarttaxi
