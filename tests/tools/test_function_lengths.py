#!/usr/bin/env python3
"""Tests for tools/function_lengths.py's scanner on a small C++ file that holds the cases
it must get right: literals and comments with braces, member initialisers, operators,
a namespace-scope lambda, an out-of-class template method, extern "C".

Run: python3 tests/tools/test_function_lengths.py (stdlib unittest; CTest runs it)
"""

import os
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
sys.dont_write_bytecode = True
sys.path.insert(0, os.path.join(REPO, "tools"))

import function_lengths as fl  # noqa: E402


SOURCE = r'''#include <x>
#define BRACE {
namespace a {
namespace {
const auto kF = [](int x) {
    return x;
};
constexpr int kT[] = {1, 2, 3};
struct S : B<int> {
    S(int x) : a_{x}, b_(2) {
        f();
    }
    int size() const { return 1'000; }
  public:
    bool operator==(const S& o) const {
        return "}" != '}';
    }
    auto operator()(int) -> int {
        return R"x(})x"[0];
    }
    ~S() {}
    int a_{0};
    std::function<void(int)> g{[](int) {}};
};
}  // namespace
template <class T>
std::vector<T> Foo<T>::Bar(std::function<bool(int)> f = {}) noexcept {
    auto l = [&] { return 1; };
    // }
    /* } */
    return {};
}
S::S() : x{1} {}
extern "C" {
int c_fn(void) {
    return 0;
}
}
}  // namespace a
'''

EXPECTED = [
    (3, 5, "kF (lambda)"),
    (3, 10, "S::S"),
    (1, 13, "S::size"),
    (3, 15, "S::operator=="),
    (3, 18, "S::operator()"),
    (1, 21, "S::~S"),
    (7, 26, "Foo<T>::Bar"),
    (1, 33, "S::S"),
    (3, 35, "c_fn"),
]


class FunctionLengthsTest(unittest.TestCase):
    def test_scanner(self):
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "sample.cpp")
            with open(path, "w") as f:
                f.write(SOURCE)
            found = fl.find_functions(path)
        for want in EXPECTED:
            with self.subTest(function=want[2], line=want[1]):
                self.assertIn(want, found, "finds %s: %d lines from line %d" % (want[2], want[0], want[1]))
        self.assertEqual(len(found), len(EXPECTED), "nothing else: %r" % (found,))


if __name__ == "__main__":
    unittest.main()
