#include "api/erasure.h"

#include "storage/event_log.h"
#include "storage/events/people_events.h"
#include "storage/reducer_host.h"

namespace hri {

Result<nlohmann::json> erase_person(EventLog& log, ReducerHost* host, const ErasureRequest& r) {
  if (r.user_id.empty()) return Status::InvalidArgument("no user id to erase", "/user_id");
  Event e;
  e.type = kUserErased;
  e.source = r.requested_by;  // who asked (the token's principal through the API)
  e.session = "people";
  e.user_id = r.user_id;
  e.occurred_at = now_micros();
  e.payload = UserErased{r.user_id, r.requested_by, r.reason};
  if (Status s = log.catalogue().validate(e); !s.ok()) return s;
  auto appended = log.append({e});
  if (!appended.ok()) return appended.status().with_context("appending user.erased");
  const std::int64_t seq = appended->seqs.at(0);
  bool applied = host == nullptr || host->wait_applied(seq, r.wait);

  // The keys go whether or not the reducers have caught up: from now on nothing reads them.
  std::int64_t destroyed = 0;
  std::vector<std::string> subjects;
  for (const std::string& prefix : {r.user_id, r.user_id + "/"}) {
    auto keys = log.subjects(prefix);
    if (!keys.ok()) return keys.status().with_context("listing the person's keys");
    for (const auto& k : *keys)
      if (k.subject == r.user_id || k.subject.rfind(r.user_id + "/", 0) == 0)
        subjects.push_back(k.subject);
  }
  std::sort(subjects.begin(), subjects.end());
  subjects.erase(std::unique(subjects.begin(), subjects.end()), subjects.end());
  for (const std::string& s : subjects) {
    Status st = log.shred_key(s);
    if (st.ok())
      ++destroyed;
    else if (st.code() != Status::Code::kNotFound)
      return st.with_context("destroying " + s);
  }
  std::vector<std::string> needles = r.needles;
  needles.push_back(r.user_id);
  auto scrubbed = log.scrub_quarantine(needles);
  if (!scrubbed.ok()) return scrubbed.status().with_context("scrubbing the quarantine");

  std::int64_t resealed = 0;
  if (applied) {
    if (Status s = log.rotate_checkpoint_key(); !s.ok())
      return s.with_context("destroying the checkpoint key");
    if (host) {
      if (Status s = host->save_checkpoints_now(); !s.ok())
        return s.with_context("saving the checkpoints afresh");
      resealed = static_cast<std::int64_t>(host->names().size());
    }
  }
  nlohmann::json out = {{"user_id", r.user_id},
                        {"seq", seq},
                        {"keys_destroyed", destroyed},
                        {"quarantine_removed", *scrubbed},
                        {"checkpoints_resealed", resealed}};
  if (!applied)
    return Status::Unavailable("the reducers did not apply the erasure within " +
                               std::to_string(r.wait.count()) +
                               " ms; the keys are destroyed, the checkpoints are not yet resealed");
  return out;
}

}  // namespace hri
