// Command-line parsing for `lumenfarm`: strict (an unknown flag or a malformed number is
// an error naming the flag), no dependency beyond the standard library and the usage
// error.
#pragma once

#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "util/usage_error.h"

namespace lumenfarm {

class ArgList {
  public:
    ArgList(int argc, char** argv, int first) {
        for (int i = first; i < argc; ++i) args_.emplace_back(argv[i]);
    }
    bool Done() const { return pos_ >= args_.size(); }
    const std::string& Next() { return args_[pos_++]; }
    // The value after flag `flag`.
    std::string Value(const std::string& flag) {
        if (Done()) throw UsageError(flag + " needs a value");
        return Next();
    }
    int64_t Int(const std::string& flag, int64_t lo, int64_t hi) {
        const std::string v = Value(flag);
        size_t used = 0;
        long long n = 0;
        try {
            n = std::stoll(v, &used);
        } catch (const std::exception&) {
            used = 0;
        }
        if (used != v.size() || v.empty())
            throw UsageError(flag + ": '" + v + "' is not an integer");
        if (n < lo || n > hi)
            throw UsageError(flag + ": " + v + " is outside [" + std::to_string(lo) +
                             ", " + std::to_string(hi) + "]");
        return n;
    }
    double Real(const std::string& flag, double lo, double hi) {
        const std::string v = Value(flag);
        size_t used = 0;
        double d = 0;
        try {
            d = std::stod(v, &used);
        } catch (const std::exception&) {
            used = 0;
        }
        if (used != v.size() || v.empty() || !(d >= lo && d <= hi))
            throw UsageError(flag + ": '" + v + "' is not a number in [" + Number(lo) +
                             ", " + Number(hi) + "]");
        return d;
    }

  private:
    // %g: a bound of 1e-07 prints as 1e-07, not as std::to_string's 0.000000.
    static std::string Number(double d) {
        char buf[32];
        std::snprintf(buf, sizeof(buf), "%g", d);
        return buf;
    }
    std::vector<std::string> args_;
    size_t pos_ = 0;
};

}  // namespace lumenfarm
