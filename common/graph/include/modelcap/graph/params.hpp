// Typed node parameters: each node declares its parameters (name, type, default,
// description); values come from `--param name=value` and launch files. An unknown or
// ill-typed parameter is an error at start.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <variant>
#include <vector>

#include "modelcap/core/status.hpp"

namespace modelcap {

// A list parameter's value is written "[a, b]" or "a,b" (a launch file's YAML list arrives as
// the first); string-list items are trimmed, empty ones skipped.
using ParamValue =
    std::variant<bool, int64_t, double, std::string, std::vector<double>, std::vector<std::string>>;

const char* paramTypeName(const ParamValue& v);
std::string formatParam(const ParamValue& v);

struct ParamSpec {
  std::string name;
  ParamValue defaultValue;
  ParamValue value;
  std::string description;
  bool overridden = false;
};

class ParamSet {
 public:
  // Raw "name=value" overrides, checked when the parameter is declared.
  Status addOverride(const std::string& spec);

  // Declares a parameter and returns its value (the override when given). An override of
  // the wrong type is recorded as an error, reported by check().
  bool declare(const std::string& name, bool def, const std::string& description);
  int64_t declare(const std::string& name, int64_t def, const std::string& description);
  int declare(const std::string& name, int def, const std::string& description);
  double declare(const std::string& name, double def, const std::string& description);
  std::string declare(const std::string& name, const std::string& def,
                      const std::string& description);
  std::string declare(const std::string& name, const char* def, const std::string& description);
  std::vector<double> declare(const std::string& name, const std::vector<double>& def,
                              const std::string& description);
  std::vector<std::string> declare(const std::string& name, const std::vector<std::string>& def,
                                   const std::string& description);

  // After all declarations: fails on overrides of undeclared names and ill-typed values.
  Status check() const;

  const std::vector<ParamSpec>& specs() const { return specs_; }
  const ParamSpec* find(const std::string& name) const;
  // A table for --help: name, type, default, description.
  std::string helpText() const;

 private:
  ParamValue declareValue(const std::string& name, ParamValue def, const std::string& description);

  std::map<std::string, std::string> overrides_;
  std::vector<ParamSpec> specs_;
  std::vector<std::string> errors_;
};

// Parses `text` as the type of `like`. Lists are "[1, 2.5, 3]" or "1,2.5,3".
Result<ParamValue> parseParamAs(const ParamValue& like, const std::string& text);

}  // namespace modelcap
