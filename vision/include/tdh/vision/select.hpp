// The k-th smallest value of a small array, as std::nth_element finds it,
// without its data-dependent branches.
//
// The pipe locator takes a median of a few dozen to a few thousand values
// for every band pair it weighs (width ratios, darkness, the taper's slopes).
// std::nth_element branches on every comparison; on a camera's new frame
// those outcomes are a coin toss, and each miss costs the processor a
// pipeline refill (about a tenth of a frame's detection time went there).
// Here each partition step is a compare that feeds an index, not a jump.
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

namespace tdh::vision {

// The value std::nth_element(v.begin(), v.begin() + k, v.end()) leaves at
// v[k]: the k-th smallest (0-based) of v, which is reordered. For values
// without NaN (a NaN has no place in the order; the result is then one of
// the values, unspecified which). Requires k < v.size().
template <typename T>
T kth_smallest(std::vector<T>& v, std::size_t k) {
  T* a = v.data();
  std::size_t lo = 0, hi = v.size();
  // Quickselect on [lo, hi), pivot the median of three. A bad run of pivots
  // (which these values never give) hands over to the library's introselect.
  int rounds = 0;
  for (std::size_t n = hi; n > 1; n >>= 1) rounds += 2;
  while (hi - lo > 16) {
    if (rounds-- == 0) {
      std::nth_element(a + lo, a + k, a + hi);
      return a[k];
    }
    const T x0 = a[lo], x1 = a[lo + (hi - lo) / 2], x2 = a[hi - 1];
    const T p = std::max(std::min(x0, x1), std::min(std::max(x0, x1), x2));
    // [lo, j) < p, then [j, m) == p, then [m, hi) > p: two branch-free
    // Lomuto passes (the swap is unconditional, the index moves by the
    // comparison's outcome).
    std::size_t j = lo;
    for (std::size_t i = lo; i < hi; ++i) {
      const T x = a[i];
      a[i] = a[j];
      a[j] = x;
      j += static_cast<std::size_t>(x < p);
    }
    if (k < j) {
      hi = j;  // p itself is not below p: j < hi, the range shrinks
      continue;
    }
    std::size_t m = j;
    for (std::size_t i = j; i < hi; ++i) {
      const T x = a[i];
      a[i] = a[m];
      a[m] = x;
      m += static_cast<std::size_t>(!(p < x));
    }
    if (k < m) return p;
    lo = m;  // p lies in [j, m): m > j >= lo
  }
  // A few values left: each one's rank by counting (ties broken by place).
  for (std::size_t i = lo; i < hi; ++i) {
    std::size_t rank = 0;
    for (std::size_t j = lo; j < hi; ++j)
      rank += static_cast<std::size_t>(a[j] < a[i]) + static_cast<std::size_t>(j < i && a[j] == a[i]);
    if (lo + rank == k) return a[i];
  }
  return a[k];  // not reached for values without NaN
}

// The median as the locator uses it: the value at position size / 2 of the
// sorted values (the upper one of an even count). Requires a non-empty v.
template <typename T>
T median_of(std::vector<T>& v) {
  return kth_smallest(v, v.size() / 2);
}

}  // namespace tdh::vision
