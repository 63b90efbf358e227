// The usage text of each `lumenfarm` verb: `lumenfarm help [VERB]`, `lumenfarm VERB
// --help` and `-h` print it (README's usage blocks are checked against it by
// tests/tools/test_readme_usage.py).
#pragma once

#include <string>

namespace lumenfarm {

// The verb's usage, or null for an unknown verb.
const char* VerbUsage(const std::string& verb);
// Every verb's usage, then the notes common to all (exit codes).
std::string FullUsage();
// The verbs, space-separated, in the order FullUsage lists them.
const char* VerbNames();

}  // namespace lumenfarm
