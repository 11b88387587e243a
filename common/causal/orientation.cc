#include "common/causal/orientation.h"

#include <cstdio>
#include <cstdlib>
#include <deque>
#include <utility>

namespace avdrl::causal {
namespace {

// Sets both marks of u-v to tails when the edge exists (the reference's two-node
// reset_orientations(Tail, {u, v}); the two writes touch different nodes' sets, so their order does
// not matter).
void MakeUndirected(int u, int v, Pag* pag) {
  if (u == v || !pag->Adjacent(u, v)) return;
  pag->SetMark(u, v, Mark::kTail);
  pag->SetMark(v, u, Mark::kTail);
}

// {x for x in pool if keep(x)}
template <typename Keep>
PySet Comprehension(const PySet& pool, Keep&& keep) {
  PySet out;
  pool.ForEach([&](int x) {
    if (keep(x)) out.Add(x);
  });
  return out;
}

// The recursion of find_uncovered_path with its shrinking pool of usable nodes.
std::optional<std::vector<int>> UncoveredPathIn(const Pag& pag, int x, int y, int nx, int ny,
                                                const PySet& pool,
                                                const EdgeCondition& condition) {
  if (nx == ny) return std::vector<int>{nx};
  const PySet rest = pool.Without({x, y, nx, ny});
  if (condition(nx, ny) && !pag.Adjacent(nx, y) && !pag.Adjacent(x, ny)) {
    return std::vector<int>{nx, ny};
  }
  // {c for c in find_adjacent_nodes(nx, rest) if condition(nx, c) and not connected(x, c)}
  const PySet extensions = Comprehension(pag.AdjacentSet(nx).Intersection(rest), [&](int c) {
    return condition(nx, c) && !pag.Adjacent(x, c);
  });
  for (int c : extensions.Elements()) {
    std::optional<std::vector<int>> tail = UncoveredPathIn(pag, nx, y, c, ny, rest, condition);
    if (tail.has_value()) {
      std::vector<int> path{nx};
      path.insert(path.end(), tail->begin(), tail->end());
      return path;
    }
  }
  return std::nullopt;
}

using RuleFn = bool (*)(const SeparationSets&, Pag*);

bool Rule1(const SeparationSets&, Pag* pag) { return OrientRule1(pag); }
bool Rule2(const SeparationSets&, Pag* pag) { return OrientRule2(pag); }
bool Rule3(const SeparationSets&, Pag* pag) { return OrientRule3(pag); }
bool Rule4(const SeparationSets& s, Pag* pag) { return OrientRule4(s, pag); }
bool Rule5(const SeparationSets&, Pag* pag) { return OrientRule5(pag); }
bool Rule6(const SeparationSets&, Pag* pag) { return OrientRule6(pag); }
bool Rule7(const SeparationSets&, Pag* pag) { return OrientRule7(pag); }
bool Rule8(const SeparationSets&, Pag* pag) { return OrientRule8(pag); }
bool Rule9(const SeparationSets&, Pag* pag) { return OrientRule9(pag); }
bool Rule10(const SeparationSets&, Pag* pag) { return OrientRule10(pag); }

constexpr RuleFn kRules[] = {Rule1, Rule2, Rule3, Rule4, Rule5, Rule6, Rule7, Rule8, Rule9, Rule10};
constexpr int kNumRules = 10;

}  // namespace

bool IsPossibleCollider(const Pag& pag, int x, int middle, int y) {
  if (x == y || !pag.Adjacent(x, middle) || !pag.Adjacent(middle, y)) return false;
  return pag.Adjacent(x, y) ||
         (pag.MarkAt(x, middle) == Mark::kArrow && pag.MarkAt(y, middle) == Mark::kArrow);
}

PySet PossibleChildrenIn(const Pag& pag, int parent, const PySet& pool) {
  return Comprehension(pool, [&](int v) { return pag.IsPossibleParent(parent, v); });
}

PySet PossibleParentsIn(const Pag& pag, int child, const PySet& pool) {
  return Comprehension(pool, [&](int v) { return pag.IsPossibleParent(v, child); });
}

std::vector<bool> PossibleAncestors(const Pag& pag, int target) {
  // A yes/no question for each node, so any complete search gives the reference's answers.
  const int n = pag.num_nodes();
  std::vector<bool> ancestor(n, false);
  std::deque<int> queue{target};
  while (!queue.empty()) {
    const int w = queue.front();
    queue.pop_front();
    for (int u : pag.Neighbors(w)) {
      if (!ancestor[u] && u != target && pag.IsPossibleParent(u, w)) {
        ancestor[u] = true;
        queue.push_back(u);
      }
    }
  }
  return ancestor;
}

std::optional<std::vector<int>> FindUncoveredPath(const Pag& pag, int x, int y, int nx, int ny,
                                                  const EdgeCondition& condition) {
  if (nx == ny) return std::vector<int>{nx};
  const EdgeCondition adjacency = [&pag](int a, int b) { return pag.Adjacent(a, b); };
  return UncoveredPathIn(pag, x, y, nx, ny, pag.nodes_set(), condition ? condition : adjacency);
}

int FindDiscriminatingPathStart(const Pag& pag, int a, int b, int c) {
  const PySet pool = pag.nodes_set().Without({a, b, c});
  PySet frontier = PySet::Of({a});
  PySet visited = PySet::Of({a, b, c});
  while (!frontier.empty()) {
    PySet next;
    for (int current : frontier.Elements()) {
      // (_graph[current][Directed] - {b, c}) & pool
      const PySet d_nodes = pag.MarkSet(current, Mark::kArrow).Without({b, c}).Intersection(pool);
      for (int d : d_nodes.Elements()) {
        if (!pag.Adjacent(d, c)) return d;
        if (!visited.Contains(d) && pag.IsParent(d, c) && pag.MarkAt(current, d) == Mark::kArrow) {
          next.Add(d);
        }
      }
    }
    visited.Update(next);
    frontier = std::move(next);
  }
  return -1;
}

void OrientVStructures(const SeparationSets& sepsets, Pag* pag) {
  for (int z : pag->nodes_set().Elements()) {
    const std::vector<int> neighbors = pag->AdjacentSet(z).Elements();
    for (size_t i = 0; i < neighbors.size(); ++i) {
      for (size_t j = i + 1; j < neighbors.size(); ++j) {
        const int x = neighbors[i];
        const int y = neighbors[j];
        if (pag->Adjacent(x, y) || sepsets.Contains(x, y, z)) continue;
        pag->SetMark(x, z, Mark::kArrow);
        pag->SetMark(y, z, Mark::kArrow);
      }
    }
  }
}

// R1: a *-> b o-* c, a and c not adjacent => b --> c.
bool OrientRule1(Pag* pag) {
  bool modified = false;
  for (int b : pag->nodes_set().Elements()) {
    // The writes below never touch b's arrowhead set, so a snapshot iterates as the live set does.
    const std::vector<int> a_nodes = pag->MarkSet(b, Mark::kArrow).Elements();
    const std::vector<int> c_nodes = pag->MarkSet(b, Mark::kCircle).Copy().Elements();
    for (int a : a_nodes) {
      for (int c : c_nodes) {
        if (pag->Adjacent(a, c)) continue;
        pag->SetMark(c, b, Mark::kTail);
        pag->SetMark(b, c, Mark::kArrow);
        modified = true;
      }
    }
  }
  return modified;
}

// R2: a *-o c and (a *-> b --> c or a --> b *-> c) => arrowhead at c on a-c.
bool OrientRule2(Pag* pag) {
  bool modified = false;
  const std::vector<int> nodes = pag->nodes_set().Elements();
  for (int b : nodes) {
    // Only the sets of c != b change below.
    const std::vector<int> a_nodes = pag->MarkSet(b, Mark::kArrow).Elements();
    for (int c : pag->MarkSet(b, Mark::kTail).Elements()) {
      if (pag->MarkAt(b, c) != Mark::kArrow) continue;
      for (int a : a_nodes) {
        if (pag->MarkAt(a, c) == Mark::kCircle) {
          pag->SetMark(a, c, Mark::kArrow);
          modified = true;
        }
      }
    }
  }
  for (int c : nodes) {
    const std::vector<int> b_nodes = pag->MarkSet(c, Mark::kArrow).Copy().Elements();
    for (int b : b_nodes) {
      for (int a : pag->MarkSet(b, Mark::kArrow).Elements()) {
        if (pag->MarkAt(b, a) != Mark::kTail) continue;
        if (pag->MarkAt(a, c) == Mark::kCircle) {
          pag->SetMark(a, c, Mark::kArrow);
          modified = true;
        }
      }
    }
  }
  return modified;
}

// R3: a *-> b <-* c, a and c not adjacent, a *-o d o-* c, d *-o b => d *-> b.
bool OrientRule3(Pag* pag) {
  bool modified = false;
  for (int b : pag->nodes_set().Elements()) {
    const std::vector<int> d_nodes = pag->MarkSet(b, Mark::kCircle).Copy().Elements();
    for (int d : d_nodes) {
      // Recomputed for every d: arrowheads put at b for earlier d's count here.
      const std::vector<int> ac_nodes =
          pag->MarkSet(b, Mark::kArrow).Intersection(pag->MarkSet(d, Mark::kCircle)).Elements();
      for (size_t i = 0; i < ac_nodes.size(); ++i) {
        for (size_t j = i + 1; j < ac_nodes.size(); ++j) {
          if (pag->Adjacent(ac_nodes[i], ac_nodes[j])) continue;
          pag->SetMark(d, b, Mark::kArrow);
          modified = true;
        }
      }
    }
  }
  return modified;
}

// R4: a discriminating path <d, ..., a, b, c> with b o-* c: b --> c when b is in sepset(d, c),
// otherwise a <-> b <-> c. The circle at b is not re-checked for further a's of the same (b, c), as
// in the reference.
bool OrientRule4(const SeparationSets& sepsets, Pag* pag) {
  bool modified = false;
  for (int b : pag->nodes_set().Elements()) {
    const std::vector<int> c_nodes = pag->MarkSet(b, Mark::kCircle).Copy().Elements();
    for (int c : c_nodes) {
      // find_parents(c): {p in _graph[c][Directed] with a tail at p}, built by adds.
      PySet parents_of_c;
      pag->MarkSet(c, Mark::kArrow).ForEach([&](int p) {
        if (pag->MarkAt(c, p) == Mark::kTail) parents_of_c.Add(p);
      });
      for (int a : parents_of_c.Elements()) {
        if (pag->MarkAt(b, a) != Mark::kArrow) continue;
        const int d = FindDiscriminatingPathStart(*pag, a, b, c);
        if (d < 0) continue;
        if (sepsets.Contains(d, c, b)) {
          pag->SetMark(b, c, Mark::kArrow);
          pag->SetMark(c, b, Mark::kTail);
        } else {
          pag->SetMark(b, a, Mark::kArrow);
          pag->SetMark(a, b, Mark::kArrow);
          pag->SetMark(b, c, Mark::kArrow);
          pag->SetMark(c, b, Mark::kArrow);
        }
        modified = true;
      }
    }
  }
  return modified;
}

// R5: a o-o b with an uncovered circle path <a, x, ..., y, b>, x not adjacent to b, y not adjacent
// to a => a --- b and every edge of the path ---.
bool OrientRule5(Pag* pag) {
  bool modified = false;
  const std::vector<int> nodes = pag->nodes_set().Elements();
  std::vector<std::pair<int, int>> circle_edges;
  for (int a : nodes) {
    for (int b : nodes) {
      if (pag->IsEdge(a, b, Mark::kCircle, Mark::kCircle)) circle_edges.emplace_back(a, b);
    }
  }
  const EdgeCondition circle_circle = [pag](int u, int v) {
    return pag->IsEdge(u, v, Mark::kCircle, Mark::kCircle);
  };
  for (const auto& [a, b] : circle_edges) {
    const PySet others = pag->nodes_set().Without({a, b});
    const std::vector<int> a_neighbors = Comprehension(others, [&](int v) {
      return pag->IsEdge(a, v, Mark::kCircle, Mark::kCircle) && !pag->Adjacent(b, v);
    }).Elements();
    const std::vector<int> b_neighbors = Comprehension(others, [&](int v) {
      return pag->IsEdge(b, v, Mark::kCircle, Mark::kCircle) && !pag->Adjacent(a, v);
    }).Elements();
    for (int x : a_neighbors) {
      for (int y : b_neighbors) {
        const std::optional<std::vector<int>> path = FindUncoveredPath(*pag, a, b, x, y, circle_circle);
        if (!path.has_value()) continue;
        modified = true;
        MakeUndirected(a, b, pag);
        std::vector<int> full{a};
        full.insert(full.end(), path->begin(), path->end());
        full.push_back(b);
        for (size_t i = 0; i + 1 < full.size(); ++i) MakeUndirected(full[i], full[i + 1], pag);
      }
    }
  }
  return modified;
}

// R6: a --- b o-* c => b --* c (written once per such a, as in the reference).
bool OrientRule6(Pag* pag) {
  bool modified = false;
  for (int b : pag->nodes_set().Elements()) {
    const PySet a_nodes = Comprehension(pag->MarkSet(b, Mark::kTail),
                                        [&](int a) { return pag->MarkAt(b, a) == Mark::kTail; });
    const std::vector<int> c_nodes = pag->MarkSet(b, Mark::kCircle).Copy().Elements();
    for (int i = 0; i < a_nodes.size(); ++i) {
      for (int c : c_nodes) {
        pag->SetMark(c, b, Mark::kTail);
        modified = true;
      }
    }
  }
  return modified;
}

// R7: a --o b o-* c, a and c not adjacent => b --* c.
bool OrientRule7(Pag* pag) {
  bool modified = false;
  for (int b : pag->nodes_set().Elements()) {
    const std::vector<int> a_nodes =
        Comprehension(pag->MarkSet(b, Mark::kCircle), [&](int a) {
          return pag->MarkAt(b, a) == Mark::kTail;
        }).Elements();
    const std::vector<int> c_nodes = pag->MarkSet(b, Mark::kCircle).Copy().Elements();
    for (int a : a_nodes) {
      for (int c : c_nodes) {
        if (a == c || pag->Adjacent(a, c)) continue;
        pag->SetMark(c, b, Mark::kTail);
        modified = true;
      }
    }
  }
  return modified;
}

// R8: (a --> b or a --o b), b --> c, a o-> c => a --> c.
bool OrientRule8(Pag* pag) {
  bool modified = false;
  for (int b : pag->nodes_set().Elements()) {
    const std::vector<int> a_nodes =
        Comprehension(pag->MarkSet(b, Mark::kArrow).Union(pag->MarkSet(b, Mark::kCircle)),
                      [&](int a) { return pag->MarkAt(b, a) == Mark::kTail; })
            .Elements();
    const std::vector<int> c_nodes =
        Comprehension(pag->MarkSet(b, Mark::kTail), [&](int c) {
          return pag->MarkAt(b, c) == Mark::kArrow;
        }).Elements();
    for (int a : a_nodes) {
      for (int c : c_nodes) {
        if (pag->IsEdge(a, c, Mark::kCircle, Mark::kArrow)) {
          pag->SetMark(c, a, Mark::kTail);
          modified = true;
        }
      }
    }
  }
  return modified;
}

// R9: a o-> c with an uncovered possibly directed path <a, b, ..., d, c>, b and c not adjacent =>
// a --> c. Returns after the first orientation; the fixpoint loop calls it again.
bool OrientRule9(Pag* pag) {
  const EdgeCondition possible_parent = [pag](int u, int v) { return pag->IsPossibleParent(u, v); };
  for (int a : pag->nodes_set().Elements()) {
    const std::vector<int> c_nodes = Comprehension(pag->MarkSet(a, Mark::kCircle), [&](int c) {
                                       return pag->MarkAt(a, c) == Mark::kArrow;
                                     }).Elements();
    for (int c : c_nodes) {
      const std::vector<int> b_nodes =
          Comprehension(PossibleChildrenIn(*pag, a, pag->nodes_set().Without({c, a})),
                        [&](int b) { return !pag->Adjacent(b, c); })
              .Elements();
      for (int b : b_nodes) {
        const std::vector<int> d_nodes =
            PossibleParentsIn(*pag, c, pag->nodes_set().Without({a, b, c})).Elements();
        for (int d : d_nodes) {
          if (FindUncoveredPath(*pag, a, c, b, d, possible_parent).has_value()) {
            pag->SetMark(c, a, Mark::kTail);
            return true;
          }
        }
      }
    }
  }
  return false;
}

bool OrientRule10(Pag* pag) {
  for (int c : pag->nodes_set().Elements()) {
    const PySet others = pag->nodes_set().Without({c});
    const std::vector<int> a_nodes = Comprehension(others, [&](int v) {
                                       return pag->IsEdge(v, c, Mark::kCircle, Mark::kArrow);
                                     }).Elements();
    if (a_nodes.empty()) continue;
    const std::vector<int> bd_nodes = Comprehension(others, [&](int v) {
                                        return pag->IsEdge(v, c, Mark::kTail, Mark::kArrow);
                                      }).Elements();
    if (bd_nodes.size() < 2) continue;
    for (int a : a_nodes) {
      const std::vector<int> children =
          PossibleChildrenIn(*pag, a, pag->nodes_set().Without({a, c})).Elements();
      if (children.size() < 2) continue;
      for (size_t i = 0; i < bd_nodes.size(); ++i) {
        for (size_t j = i + 1; j < bd_nodes.size(); ++j) {
          const int b = bd_nodes[i];
          const int d = bd_nodes[j];
          // The graph does not change until a tail is written, so each path search is done once.
          std::vector<signed char> path_e(children.size(), -1);
          for (size_t ie = 0; ie < children.size(); ++ie) {
            for (size_t jf = 0; jf < children.size(); ++jf) {
              const int e = children[ie];
              const int f = children[jf];
              if (e == f || pag->Adjacent(e, f)) continue;
              if (path_e[ie] < 0) path_e[ie] = FindUncoveredPath(*pag, a, c, e, b).has_value();
              if (!path_e[ie]) continue;
              if (FindUncoveredPath(*pag, a, c, f, d).has_value()) {
                pag->SetMark(c, a, Mark::kTail);
                return true;
              }
            }
          }
        }
      }
    }
  }
  return false;
}

void MaximallyOrient(std::initializer_list<int> rules, const SeparationSets& sepsets, Pag* pag) {
  for (int rule : rules) {
    if (rule < 1 || rule > kNumRules) {
      std::fprintf(stderr, "MaximallyOrient: rule %d is not in 1..10\n", rule);
      std::abort();
    }
  }
  bool modified = true;
  while (modified) {
    modified = false;
    for (int rule : rules) modified = kRules[rule - 1](sepsets, pag) || modified;
  }
}

}  // namespace avdrl::causal
