#include "tdh/vision/select.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <random>
#include <vector>

namespace tdh::vision {
namespace {

// The value a full sort puts at k, which every exact selection must give.
template <typename T>
T sorted_at(std::vector<T> v, std::size_t k) {
  std::sort(v.begin(), v.end());
  return v[k];
}

TEST(KthSmallest, GivesTheSortedValueAtEveryPositionOfSmallArrays) {
  std::mt19937 gen(11);
  for (std::size_t n = 1; n <= 40; ++n) {
    std::uniform_int_distribution<int> few(0, 5);  // many ties
    std::vector<double> v(n);
    for (double& x : v) x = few(gen) * 0.25;
    for (std::size_t k = 0; k < n; ++k) {
      std::vector<double> w = v;
      EXPECT_EQ(kth_smallest(w, k), sorted_at(v, k)) << "n " << n << " k " << k;
      std::sort(w.begin(), w.end());  // only reordered: the same values
      std::vector<double> s = v;
      std::sort(s.begin(), s.end());
      EXPECT_EQ(w, s);
    }
  }
}

TEST(KthSmallest, MatchesNthElementOnLargeArraysOfDoublesAndFloats) {
  std::mt19937 gen(5);
  std::normal_distribution<double> nd(1.0, 0.03);
  for (std::size_t n : {17u, 80u, 81u, 255u, 1000u, 12720u}) {
    std::vector<double> d(n);
    std::vector<float> f(n);
    for (std::size_t i = 0; i < n; ++i) {
      d[i] = nd(gen);
      f[i] = static_cast<float>(std::round(d[i] * 200.0) / 200.0);  // ties among floats
    }
    for (std::size_t k : {std::size_t{0}, n / 3, n / 2, n - 1}) {
      std::vector<double> a = d, b = d;
      std::nth_element(b.begin(), b.begin() + static_cast<long>(k), b.end());
      EXPECT_EQ(kth_smallest(a, k), b[k]) << "doubles n " << n << " k " << k;
      std::vector<float> fa = f, fb = f;
      std::nth_element(fb.begin(), fb.begin() + static_cast<long>(k), fb.end());
      EXPECT_EQ(kth_smallest(fa, k), fb[k]) << "floats n " << n << " k " << k;
    }
  }
}

TEST(KthSmallest, HandlesSortedReversedAndConstantInput) {
  // The orders that make a naive pivot quadratic (the median of three and
  // the equal-to-pivot group are there for them): the result is exact
  // whatever the order, and a single value or two are handled.
  const std::size_t n = 5001;
  std::vector<double> up(n), down(n), same(n, 0.73);
  for (std::size_t i = 0; i < n; ++i) {
    up[i] = static_cast<double>(i);
    down[i] = static_cast<double>(n - i);
  }
  EXPECT_EQ(median_of(up), 2500.0);
  EXPECT_EQ(median_of(down), 2501.0);
  EXPECT_EQ(median_of(same), 0.73);
  std::vector<int> one{42};
  EXPECT_EQ(median_of(one), 42);
  std::vector<int> two{9, 4};
  EXPECT_EQ(median_of(two), 9);  // the upper of an even count, as v[size / 2]
}

}  // namespace
}  // namespace tdh::vision
