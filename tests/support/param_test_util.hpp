// Node parameter tests: what a node's declaration (declareXParams) makes of a set of
// `name=value` overrides, as the node's start-up would: the overrides parsed, declared,
// unknown names refused (ParamSet::check) and the options validated.
#pragma once

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "modelcap/graph/params.hpp"

namespace modelcap::testing {

// Success when the overrides are refused with a message that contains `what`.
template <typename Declare>
::testing::AssertionResult paramsRefused(Declare declare, const std::vector<std::string>& overrides,
                                         const std::string& what) {
  ParamSet p;
  Status s = Status::ok();
  for (const auto& o : overrides) {
    if (s = p.addOverride(o); !s.isOk()) break;
  }
  if (s.isOk()) {
    auto r = declare(p);
    s = p.check();
    if (s.isOk()) s = r.isOk() ? r->validate() : r.status();
  }
  if (s.isOk()) return ::testing::AssertionFailure() << "accepted, expected '" << what << "'";
  if (s.message().find(what) == std::string::npos)
    return ::testing::AssertionFailure() << "refused without '" << what << "': " << s.message();
  return ::testing::AssertionSuccess();
}

}  // namespace modelcap::testing
