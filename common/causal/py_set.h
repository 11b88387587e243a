// PySet: the iteration order of CPython 3.11's built-in `set` for small non-negative int keys.
//
// causality-lab iterates Python sets of node ids almost everywhere (neighbour sets, PDS sets, the
// per-node edge-mark sets of its graphs), and which conditioning set is tried first, which
// discriminating path R4 finds, which edge a rule orients first, all follow that order. For ints,
// hash(k) == k, so the order depends only on the set's hash-table layout: its size, and where each
// key landed given the history of insertions and deletions. PySet keeps the same layout as CPython
// 3.11 does for the same sequence of operations, so iterating it gives Python's order. (Hash
// randomisation, PYTHONHASHSEED, affects only str/bytes keys, never ints.)
//
// What is reproduced (Objects/setobject.c, CPython 3.11):
//  - a table of 2^k >= 8 slots; a key starts at slot (key & mask); a probe looks at that slot and,
//    when at least 9 slots follow it, the 9 after it (linear probing), then jumps to
//    (i * 5 + 1 + perturb) & mask with perturb = key >> 5, >> 10, ...;
//  - discard leaves a dummy in the slot; add of a new key goes into the last dummy met on its probe
//    sequence before the first never-used slot, or else into that slot;
//  - a table grows when 5 * fill >= 3 * mask (fill counts used and dummy slots) to the smallest
//    power of two above 4 * size, re-inserting the live keys in slot order (dummies vanish);
//  - copy / update (set_merge): one resize up front when 5 * (fill + other) >= 3 * mask (to the
//    smallest power of two above 2 * (size + other)); into an empty set of the same table size
//    without dummies the layout is copied slot by slot; into another empty set the keys are
//    re-inserted in the other's slot order; otherwise added one by one;
//  - a - b copies a and discards b's keys when len(a) / 4 > len(b), and otherwise adds a's keys not
//    in b to a new set in a's order; difference_update rebuilds the table when more than a quarter
//    of the slots are dummies; a & b adds, in the order of the smaller set (b on a tie), the keys
//    that are in the other.
// tests/common/causal/py_set_test.cc checks these against Python 3.11 on random operation
// sequences.
//
// Thread safety: const methods may run concurrently; mutation needs external locking.
#ifndef AVDRL_COMMON_CAUSAL_PY_SET_H_
#define AVDRL_COMMON_CAUSAL_PY_SET_H_

#include <cstddef>
#include <initializer_list>
#include <vector>

#include "absl/container/inlined_vector.h"
#include "absl/types/span.h"

namespace avdrl::causal {

class PySet {
 public:
  // set()
  PySet();

  // set(list) for a list, tuple or generator (also a set literal {a, b} or a comprehension): the
  // keys added one by one in the given order. REQUIRES: keys >= 0.
  static PySet FromSequence(absl::Span<const int> keys);
  static PySet Of(std::initializer_list<int> keys) {
    return FromSequence(absl::MakeConstSpan(keys.begin(), keys.size()));
  }

  int size() const { return used_; }
  bool empty() const { return used_ == 0; }
  bool Contains(int key) const;

  // s.add(key). REQUIRES: key >= 0.
  void Add(int key);
  // s.discard(key).
  void Discard(int key);
  // s.update(other) / s |= other.
  void Update(const PySet& other);
  // s.difference_update(other) / s -= other.
  void DifferenceUpdate(const PySet& other);
  // s.clear()
  void Clear();

  // s.copy() (also set(s)).
  PySet Copy() const;
  // s | other
  PySet Union(const PySet& other) const;
  // s & other
  PySet Intersection(const PySet& other) const;
  // s - other
  PySet Difference(const PySet& other) const;
  // s - {keys...}: the literal is built first (its size is what Difference looks at).
  PySet Without(std::initializer_list<int> keys) const { return Difference(Of(keys)); }

  // The keys in iteration order (list(s)).
  std::vector<int> Elements() const;

  // Calls fn(key) in iteration order. The set must not change during the call.
  template <typename Fn>
  void ForEach(Fn&& fn) const {
    for (int key : table_) {
      if (key >= 0) fn(key);
    }
  }

  // Layout details, for tests.
  int table_size() const { return static_cast<int>(table_.size()); }
  int fill() const { return fill_; }

 private:
  static constexpr int kUnused = -1;
  static constexpr int kDummy = -2;
  using Table = absl::InlinedVector<int, 8>;

  // The slot holding `key`, or -1.
  std::ptrdiff_t Find(int key) const;
  void Resize(std::size_t min_used);
  static void InsertClean(Table* table, std::size_t mask, int key);
  void Merge(const PySet& other);

  Table table_;        // kUnused, kDummy or a key per slot
  std::size_t mask_;   // table_.size() - 1
  int fill_ = 0;       // live + dummy slots
  int used_ = 0;       // live slots
};

}  // namespace avdrl::causal

#endif  // AVDRL_COMMON_CAUSAL_PY_SET_H_
