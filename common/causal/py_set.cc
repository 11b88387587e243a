#include "common/causal/py_set.h"

#include <cstdio>
#include <cstdlib>
#include <utility>

namespace avdrl::causal {
namespace {

constexpr std::size_t kMinSize = 8;      // PySet_MINSIZE
constexpr std::size_t kLinearProbes = 9;  // LINEAR_PROBES
constexpr int kPerturbShift = 5;          // PERTURB_SHIFT

void RequireKey(int key) {
  if (key < 0) {
    std::fprintf(stderr, "PySet: key %d is negative (only hash(k) == k keys are emulated)\n", key);
    std::abort();
  }
}

// The growth a set_add / difference_update asks for: 4 * size (2 * size for huge sets).
std::size_t GrowthTarget(int used) {
  return used > 50000 ? static_cast<std::size_t>(used) * 2 : static_cast<std::size_t>(used) * 4;
}

}  // namespace

PySet::PySet() : table_(kMinSize, kUnused), mask_(kMinSize - 1) {}

PySet PySet::FromSequence(absl::Span<const int> keys) {
  PySet s;
  for (int key : keys) s.Add(key);
  return s;
}

std::ptrdiff_t PySet::Find(int key) const {
  if (key < 0) return -1;
  std::size_t perturb = static_cast<std::size_t>(key);
  std::size_t i = static_cast<std::size_t>(key) & mask_;
  while (true) {
    // The slot itself and, when they exist, the next kLinearProbes slots.
    const std::size_t last = i + kLinearProbes <= mask_ ? i + kLinearProbes : i;
    for (std::size_t j = i; j <= last; ++j) {
      const int entry = table_[j];
      if (entry == kUnused) return -1;
      if (entry == key) return static_cast<std::ptrdiff_t>(j);
    }
    perturb >>= kPerturbShift;
    i = (i * 5 + 1 + perturb) & mask_;
  }
}

bool PySet::Contains(int key) const { return Find(key) >= 0; }

void PySet::Add(int key) {
  RequireKey(key);
  std::size_t perturb = static_cast<std::size_t>(key);
  std::size_t i = static_cast<std::size_t>(key) & mask_;
  std::ptrdiff_t free_slot = -1;  // the last dummy seen
  std::size_t unused = 0;
  bool found_unused = false;
  while (!found_unused) {
    const std::size_t last = i + kLinearProbes <= mask_ ? i + kLinearProbes : i;
    for (std::size_t j = i; j <= last; ++j) {
      const int entry = table_[j];
      if (entry == kUnused) {
        unused = j;
        found_unused = true;
        break;
      }
      if (entry == key) return;  // already present
      if (entry == kDummy) free_slot = static_cast<std::ptrdiff_t>(j);
    }
    if (found_unused) break;
    perturb >>= kPerturbShift;
    i = (i * 5 + 1 + perturb) & mask_;
  }
  if (free_slot >= 0) {
    table_[static_cast<std::size_t>(free_slot)] = key;
    ++used_;
    return;
  }
  table_[unused] = key;
  ++fill_;
  ++used_;
  if (static_cast<std::size_t>(fill_) * 5 < mask_ * 3) return;
  Resize(GrowthTarget(used_));
}

void PySet::Discard(int key) {
  const std::ptrdiff_t slot = Find(key);
  if (slot < 0) return;
  table_[static_cast<std::size_t>(slot)] = kDummy;
  --used_;
}

void PySet::InsertClean(Table* table, std::size_t mask, int key) {
  Table& t = *table;
  std::size_t perturb = static_cast<std::size_t>(key);
  std::size_t i = static_cast<std::size_t>(key) & mask;
  while (true) {
    if (t[i] == kUnused) {
      t[i] = key;
      return;
    }
    if (i + kLinearProbes <= mask) {
      for (std::size_t j = 1; j <= kLinearProbes; ++j) {
        if (t[i + j] == kUnused) {
          t[i + j] = key;
          return;
        }
      }
    }
    perturb >>= kPerturbShift;
    i = (i * 5 + 1 + perturb) & mask;
  }
}

void PySet::Resize(std::size_t min_used) {
  std::size_t new_size = kMinSize;
  while (new_size <= min_used) new_size <<= 1;
  // The minimum-size table is built in; with no dummies there is nothing to rebuild.
  if (new_size == kMinSize && mask_ == kMinSize - 1 && fill_ == used_) return;
  Table old = std::move(table_);
  table_.assign(new_size, kUnused);
  mask_ = new_size - 1;
  for (int key : old) {
    if (key >= 0) InsertClean(&table_, mask_, key);
  }
  fill_ = used_;
}

void PySet::Merge(const PySet& other) {
  if (&other == this || other.used_ == 0) return;
  if (static_cast<std::size_t>(fill_ + other.used_) * 5 >= mask_ * 3) {
    Resize(static_cast<std::size_t>(used_ + other.used_) * 2);
  }
  if (fill_ == 0 && mask_ == other.mask_ && other.fill_ == other.used_) {
    table_ = other.table_;  // same size, no dummies: slot for slot
    fill_ = other.fill_;
    used_ = other.used_;
    return;
  }
  if (fill_ == 0) {
    for (int key : other.table_) {
      if (key >= 0) InsertClean(&table_, mask_, key);
    }
    fill_ = used_ = other.used_;
    return;
  }
  for (int key : other.table_) {
    if (key >= 0) Add(key);
  }
}

void PySet::Update(const PySet& other) { Merge(other); }

void PySet::Clear() {
  table_.assign(kMinSize, kUnused);
  mask_ = kMinSize - 1;
  fill_ = used_ = 0;
}

void PySet::DifferenceUpdate(const PySet& other) {
  if (&other == this) {
    Clear();
    return;
  }
  // When `other` is more than 8 times larger, its intersection with this set is iterated instead;
  // the discards are the same, only the cost differs.
  other.ForEach([this](int key) { Discard(key); });
  if (static_cast<std::size_t>(fill_ - used_) <= mask_ / 4) return;
  Resize(GrowthTarget(used_));
}

PySet PySet::Copy() const {
  PySet out;
  out.Merge(*this);
  return out;
}

PySet PySet::Union(const PySet& other) const {
  PySet out = Copy();
  if (&other != this) out.Merge(other);
  return out;
}

PySet PySet::Intersection(const PySet& other) const {
  if (&other == this) return Copy();
  PySet out;
  const PySet* big = this;
  const PySet* small = &other;
  if (other.used_ > used_) std::swap(big, small);
  small->ForEach([&](int key) {
    if (big->Contains(key)) out.Add(key);
  });
  return out;
}

PySet PySet::Difference(const PySet& other) const {
  if ((used_ >> 2) > other.used_) {
    PySet out = Copy();
    out.DifferenceUpdate(other);
    return out;
  }
  PySet out;
  ForEach([&](int key) {
    if (!other.Contains(key)) out.Add(key);
  });
  return out;
}

std::vector<int> PySet::Elements() const {
  std::vector<int> out;
  out.reserve(static_cast<std::size_t>(used_));
  ForEach([&](int key) { out.push_back(key); });
  return out;
}

}  // namespace avdrl::causal
