/* The scheduler of robur_opt.runtime.lane_programs: an SX Function's operations reordered into runs of one
   kind, respecting every dependency, and their work slots allocated again for the new order.

   Input, per operation k in CasADi's order: op[k], arity[k] (operands that are work slots: 0, 1 or 2, or -1
   for an output, whose operand is a[k]), and CasADi's fields o[k], a[k], b[k] (an input: slot, input,
   nonzero; an output: output, slot, nonzero; a constant: slot, -, index; an operation: slot, operands).
   Output, per position t of the new order: the operation (op_out) and its row (o_out, a_out, b_out), with
   CasADi's slots replaced by new ones.  Returns the number of new slots, or -1 if memory runs out.

   The rule: keep taking the operation of the current kind with the smallest index while there is one ready
   no more than `window` places after the smallest ready index of any kind; else switch to that one's kind.
   Freed slots are reused last freed first (still in the cache). */
#include <stdlib.h>
#include <string.h>

#define KINDS 128

typedef struct { int* v; int n; } heap_t;

static void push(heap_t* h, int x) {
  int i = h->n++;
  while (i > 0) {
    int parent = (i - 1) / 2;
    if (h->v[parent] <= x) break;
    h->v[i] = h->v[parent];
    i = parent;
  }
  h->v[i] = x;
}

static int pop(heap_t* h) {
  int top = h->v[0], x = h->v[--h->n], i = 0;
  for (;;) {
    int child = 2 * i + 1;
    if (child >= h->n) break;
    if (child + 1 < h->n && h->v[child + 1] < h->v[child]) ++child;
    if (h->v[child] >= x) break;
    h->v[i] = h->v[child];
    i = child;
  }
  if (h->n) h->v[i] = x;
  return top;
}

int lane_schedule(int n, int n_slots, int window, const int* op, const int* arity, const int* o, const int* a,
                  const int* b, int* op_out, int* o_out, int* a_out, int* b_out) {
  size_t m = (size_t) n + 1;   /* never a zero-sized allocation */
  int *writer = malloc(sizeof(int) * (n_slots > 0 ? n_slots : 1)), *p0 = malloc(sizeof(int) * m),
      *p1 = malloc(sizeof(int) * m), *first_user = calloc(m, sizeof(int)), *users = malloc(sizeof(int) * 2 * m),
      *missing = malloc(sizeof(int) * m), *order = malloc(sizeof(int) * m), *position = malloc(sizeof(int) * m),
      *last = malloc(sizeof(int) * m), *slot = malloc(sizeof(int) * m), *free_slots = malloc(sizeof(int) * m),
      *storage = malloc(sizeof(int) * m), *earliest_v = malloc(sizeof(int) * m);
  char* done = calloc(m, 1);
  int counts[KINDS] = {0}, k, t, slots = 0, n_free = 0, result = -1;
  heap_t ready[KINDS], earliest = {earliest_v, 0};
  if (!writer || !p0 || !p1 || !first_user || !users || !missing || !order || !position || !last || !slot ||
      !free_slots || !storage || !earliest_v || !done) goto end;
  for (k = 0; k < n; ++k) if (op[k] < 0 || op[k] >= KINDS) goto end;
  /* the producers of each operation's operands: a slot's last writer */
  for (k = 0; k < n_slots; ++k) writer[k] = -1;
  for (k = 0; k < n; ++k) {
    p0[k] = p1[k] = -1;
    if (arity[k] < 0) p0[k] = writer[a[k]];
    if (arity[k] >= 1) p0[k] = writer[a[k]];
    if (arity[k] == 2) p1[k] = writer[b[k]];
    if (p1[k] == p0[k]) p1[k] = -1;
    if (arity[k] >= 0) writer[o[k]] = k;
  }
  /* each operation's users, and how many of its producers have not run */
  for (k = 0; k < n; ++k) {
    missing[k] = (p0[k] >= 0) + (p1[k] >= 0);
    if (p0[k] >= 0) ++first_user[p0[k] + 1];
    if (p1[k] >= 0) ++first_user[p1[k] + 1];
  }
  for (k = 0; k < n; ++k) first_user[k + 1] += first_user[k];
  {
    int* fill = position;   /* borrowed: filled again below */
    memcpy(fill, first_user, sizeof(int) * n);
    for (k = 0; k < n; ++k) {
      if (p0[k] >= 0) users[fill[p0[k]]++] = k;
      if (p1[k] >= 0) users[fill[p1[k]]++] = k;
    }
  }
  /* a heap of ready operations per kind, and one of all ready operations (scheduled ones dropped lazily) */
  for (k = 0; k < n; ++k) ++counts[op[k]];
  for (t = 0, k = 0; k < KINDS; ++k) { ready[k].v = storage + t; ready[k].n = 0; t += counts[k]; }
  for (k = 0; k < n; ++k) if (!missing[k]) { push(&ready[op[k]], k); push(&earliest, k); }
  {
    int current = n ? op[0] : 0;
    for (t = 0; t < n; ++t) {
      int first, u;
      while (done[earliest.v[0]]) pop(&earliest);
      first = earliest.v[0];
      if (!ready[current].n || ready[current].v[0] > first + window) current = op[first];
      k = pop(&ready[current]);
      done[k] = 1;
      order[t] = k;
      for (u = first_user[k]; u < first_user[k + 1]; ++u) {
        int user = users[u];
        if (!--missing[user]) { push(&ready[op[user]], user); push(&earliest, user); }
      }
    }
  }
  /* the slots for the new order: an operand's slot is free after its last use */
  for (t = 0; t < n; ++t) position[order[t]] = t;
  for (k = 0; k < n; ++k) last[k] = -1;
  for (k = 0; k < n; ++k) {
    if (p0[k] >= 0 && last[p0[k]] < position[k]) last[p0[k]] = position[k];
    if (p1[k] >= 0 && last[p1[k]] < position[k]) last[p1[k]] = position[k];
  }
  for (t = 0; t < n; ++t) {
    int s0, s1;
    k = order[t];
    s0 = p0[k] >= 0 ? slot[p0[k]] : 0;
    s1 = p1[k] >= 0 ? slot[p1[k]] : s0;   /* x op x: one producer, the same slot twice */
    if (p0[k] >= 0 && last[p0[k]] == t) free_slots[n_free++] = s0;
    if (p1[k] >= 0 && last[p1[k]] == t) free_slots[n_free++] = s1;
    op_out[t] = op[k];
    if (arity[k] < 0) { o_out[t] = o[k]; a_out[t] = s0; b_out[t] = b[k]; continue; }
    slot[k] = n_free ? free_slots[--n_free] : slots++;
    if (last[k] < 0) free_slots[n_free++] = slot[k];   /* never read: free again at once */
    o_out[t] = slot[k];
    if (arity[k] == 0) { a_out[t] = a[k]; b_out[t] = b[k]; }
    else { a_out[t] = s0; b_out[t] = arity[k] == 2 ? s1 : 0; }
  }
  result = slots;
end:
  free(writer); free(p0); free(p1); free(first_user); free(users); free(missing); free(order); free(position);
  free(last); free(slot); free(free_slots); free(storage); free(earliest_v); free(done);
  return result;
}
