/*
 * _aseha_csched: the virtual-time event scheduler of the bench (ecu_emulator/canbus/vtime.py,
 * class Scheduler) in C, as a CPython extension type with the same methods and the same order of
 * events. Host-only bench code (never part of the firmware): it only makes the bench faster.
 *
 * An event is (t_us, prio, key, action): integer microseconds, a priority at equal times (lower
 * first), an insertion-order key (lower first), and a Python callable run as action(t_us). The
 * events wait in a binary min-heap ordered by (t_us, prio, key), the tuple order Python's heapq
 * gives the reference; the keys are unique (one counter hands them out, at() and reserve() alike),
 * so no two events compare equal and both heaps pop the same sequence. One "after-instant" action
 * waits outside the heap and runs at its instant once nothing is queued at it (see run_until).
 *
 * Time, priority and key are int64_t; a Python int beyond that range, or another type, is
 * refused with the exception PyLong_AsLongLong raises (OverflowError, TypeError). The key counter
 * starts at 0 and is incremented once per at() and reserve(): 2^63 events would overflow it, far
 * beyond any run (a 1 ms bench period queues about six).
 *
 * The heap holds a strong reference to each action until it has run (or the scheduler is
 * cleared); the type takes part in the cycle collector (actions are bound methods of nodes that
 * hold the scheduler).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stdint.h>

/** One queued event. */
typedef struct
{
    int64_t t_us;     /**< when it runs, us */
    int64_t prio;     /**< order at equal times: lower first */
    int64_t key;      /**< order at equal times and priorities: lower first (unique) */
    PyObject *action; /**< called as action(t_us); a strong reference */
} csched_event_t;

/** The scheduler's state (a Python object). */
typedef struct
{
    PyObject ob_base;     /**< the object header (what PyObject_HEAD declares) */
    csched_event_t *heap; /**< min-heap by (t_us, prio, key); PyMem */
    Py_ssize_t n;         /**< events queued */
    Py_ssize_t cap;       /**< events the heap's memory holds */
    int64_t next_key;     /**< the next insertion-order key */
    int64_t now_us;       /**< the current virtual time, us */
    int64_t limit_us;     /**< run_until's end while it runs, else -1 */
    PyObject *after;      /**< the after-instant action (NULL: none); strong */
    int64_t after_us;     /**< its instant */
} csched_t;

#define CSCHED_PRIO_TASK 2 /* vtime.PRIO_TASK: at()'s default priority */

/**
 * @brief Whether event a runs before event b.
 * @param[in] a  an event
 * @param[in] b  another event
 * @return 1 if (a.t_us, a.prio, a.key) < (b.t_us, b.prio, b.key), else 0
 *
 * Scaling and overflow behaviour: comparisons only.
 */
static int event_before(const csched_event_t *a, const csched_event_t *b)
{
    int before;
    if (a->t_us != b->t_us)
    {
        before = (a->t_us < b->t_us) ? 1 : 0;
    }
    else if (a->prio != b->prio)
    {
        before = (a->prio < b->prio) ? 1 : 0;
    }
    else
    {
        before = (a->key < b->key) ? 1 : 0;
    }
    return before;
}

/**
 * @brief Queue one event (sift up).
 * @param[in,out] s       the scheduler
 * @param[in]     t_us    when it runs, us (the caller checked it is not in the past)
 * @param[in]     prio    its priority
 * @param[in]     key     its insertion-order key
 * @param[in]     action  the callable; a new reference is taken
 * @return 0, or -1 with MemoryError set (the heap is unchanged)
 *
 * Scaling and overflow behaviour: the capacity doubles from 64 events; a capacity whose size in
 * bytes would not fit a size_t is refused as MemoryError.
 */
static int heap_push(csched_t *s, int64_t t_us, int64_t prio, int64_t key, PyObject *action)
{
    if (s->n == s->cap)
    {
        Py_ssize_t cap = (s->cap > 0) ? (2 * s->cap) : 64;
        if ((size_t)cap > ((size_t)PY_SSIZE_T_MAX / sizeof(csched_event_t)))
        {
            PyErr_NoMemory();
            return -1;
        }
        csched_event_t *grown = PyMem_Realloc(s->heap, (size_t)cap * sizeof(csched_event_t));
        if (grown == NULL)
        {
            PyErr_NoMemory();
            return -1;
        }
        s->heap = grown;
        s->cap = cap;
    }
    csched_event_t e = {t_us, prio, key, action};
    Py_INCREF(action);
    Py_ssize_t i = s->n;
    s->n += 1;
    while (i > 0)
    {
        Py_ssize_t parent = (i - 1) / 2;
        if (!event_before(&e, &s->heap[parent]))
        {
            break;
        }
        s->heap[i] = s->heap[parent];
        i = parent;
    }
    s->heap[i] = e;
    return 0;
}

/**
 * @brief Remove the first event (sift down).
 * @param[in,out] s  the scheduler; at least one event queued
 * @return the event; its action's reference passes to the caller
 *
 * Scaling and overflow behaviour: indices stay below n (2 i + 2 <= 2 n fits a Py_ssize_t for any
 * heap the allocator can give).
 */
static csched_event_t heap_pop(csched_t *s)
{
    csched_event_t top = s->heap[0];
    s->n -= 1;
    Py_ssize_t n = s->n;
    if (n > 0)
    {
        csched_event_t last = s->heap[n];
        Py_ssize_t i = 0;
        for (;;)
        {
            Py_ssize_t c = (2 * i) + 1;
            if (c >= n)
            {
                break;
            }
            if (((c + 1) < n) && event_before(&s->heap[c + 1], &s->heap[c]))
            {
                c += 1;
            }
            if (!event_before(&s->heap[c], &last))
            {
                break;
            }
            s->heap[i] = s->heap[c];
            i = c;
        }
        s->heap[i] = last;
    }
    return top;
}

/**
 * @brief A Python int argument as int64_t.
 * @param[in]  obj  the argument
 * @param[out] out  its value
 * @return 0, or -1 with the exception of PyLong_AsLongLong set (TypeError, OverflowError)
 *
 * Scaling and overflow behaviour: ints outside int64_t are refused, not wrapped.
 */
static int as_i64(PyObject *obj, int64_t *out)
{
    long long v = PyLong_AsLongLong(obj);
    if ((v == -1) && (PyErr_Occurred() != NULL))
    {
        return -1;
    }
    *out = (int64_t)v;
    return 0;
}

/**
 * @brief Queue (t_us, prio, key, action) unless t_us is before now.
 * @return None, or NULL with ValueError ("event in the past", the reference's words) or
 *         MemoryError set
 *
 * Scaling and overflow behaviour: none beyond heap_push.
 */
static PyObject *queue_event(csched_t *s, int64_t t_us, int64_t prio, int64_t key, PyObject *action)
{
    if (t_us < s->now_us)
    {
        return PyErr_Format(PyExc_ValueError, "event in the past: %lld < %lld us", (long long)t_us,
                            (long long)s->now_us);
    }
    if (heap_push(s, t_us, prio, key, action) != 0)
    {
        return NULL;
    }
    Py_RETURN_NONE;
}

/**
 * @brief at(t_us, action, prio=PRIO_TASK): queue action at t_us with the next key.
 * @return None, or NULL with TypeError (argument count or types), ValueError (the past) set
 *
 * Scaling and overflow behaviour: the key counter is incremented only for a queued event.
 */
static PyObject *csched_at(csched_t *s, PyObject *const *args, Py_ssize_t nargs)
{
    int64_t t_us;
    int64_t prio = CSCHED_PRIO_TASK;
    if ((nargs < 2) || (nargs > 3))
    {
        return PyErr_Format(PyExc_TypeError,
                            "at(t_us, action, prio=2) takes 2 or 3 arguments (%zd given)", nargs);
    }
    if (as_i64(args[0], &t_us) != 0)
    {
        return NULL;
    }
    if ((nargs == 3) && (as_i64(args[2], &prio) != 0))
    {
        return NULL;
    }
    PyObject *r = queue_event(s, t_us, prio, s->next_key, args[1]);
    if (r != NULL)
    {
        s->next_key += 1;
    }
    return r;
}

/**
 * @brief reserve(): an insertion-order key taken now, for at_reserved.
 * @return the key (an int), or NULL with MemoryError set
 *
 * Scaling and overflow behaviour: see the file comment (2^63 keys).
 */
static PyObject *csched_reserve(csched_t *s, PyObject *unused)
{
    (void)unused;
    PyObject *key = PyLong_FromLongLong((long long)s->next_key);
    if (key != NULL)
    {
        s->next_key += 1;
    }
    return key;
}

/**
 * @brief at_reserved(t_us, action, prio, key): queue action with a key from reserve().
 * @return None, or NULL with TypeError or ValueError set
 *
 * Scaling and overflow behaviour: none (each key is used at most once: the caller's contract).
 */
static PyObject *csched_at_reserved(csched_t *s, PyObject *const *args, Py_ssize_t nargs)
{
    int64_t t_us;
    int64_t prio;
    int64_t key;
    if (nargs != 4)
    {
        return PyErr_Format(PyExc_TypeError,
                            "at_reserved(t_us, action, prio, key) takes 4 arguments (%zd given)",
                            nargs);
    }
    if ((as_i64(args[0], &t_us) != 0) || (as_i64(args[2], &prio) != 0)
        || (as_i64(args[3], &key) != 0))
    {
        return NULL;
    }
    return queue_event(s, t_us, prio, key, args[1]);
}

/**
 * @brief after_instant(action): run action at the current instant once nothing else is queued
 *        at it (where an event of the lowest priority queued now would run), without the heap.
 * @return None, or NULL with RuntimeError set if one is already pending
 *
 * Scaling and overflow behaviour: none.
 */
static PyObject *csched_after_instant(csched_t *s, PyObject *action)
{
    if (s->after != NULL)
    {
        PyErr_SetString(PyExc_RuntimeError, "an after-instant action is already pending");
        return NULL;
    }
    Py_INCREF(action);
    s->after = action;
    s->after_us = s->now_us;
    Py_RETURN_NONE;
}

/**
 * @brief Call action(t_us) and drop its result.
 * @param[in] action  the callable (a reference the caller owns)
 * @param[in] t_us    its argument
 * @return 0, or -1 with the action's exception set
 *
 * Scaling and overflow behaviour: t_us becomes a Python int of the same value.
 */
static int call_action(PyObject *action, int64_t t_us)
{
    PyObject *t = PyLong_FromLongLong((long long)t_us);
    if (t == NULL)
    {
        return -1;
    }
    PyObject *r = PyObject_CallOneArg(action, t);
    Py_DECREF(t);
    if (r == NULL)
    {
        return -1;
    }
    Py_DECREF(r);
    return 0;
}

/**
 * @brief run_until(t_end_us): run every event due up to t_end_us in order, then set now_us to
 *        t_end_us. The after-instant action runs as soon as nothing is queued at its instant.
 *        While it runs, limit_us is t_end_us (next_is reads it).
 * @return None, or NULL with an action's exception set: the run stops there, now_us is that
 *         event's time and limit_us is -1 again (as the reference)
 *
 * Scaling and overflow behaviour: none.
 */
static PyObject *csched_run_until(csched_t *s, PyObject *arg)
{
    int64_t t_end_us;
    if (as_i64(arg, &t_end_us) != 0)
    {
        return NULL;
    }
    s->limit_us = t_end_us;
    for (;;)
    {
        if ((s->after != NULL) && ((s->n == 0) || (s->heap[0].t_us > s->after_us)))
        {
            PyObject *action = s->after;
            s->after = NULL;
            s->now_us = s->after_us;
            int rc = call_action(action, s->after_us);
            Py_DECREF(action);
            if (rc != 0)
            {
                s->limit_us = -1;
                return NULL;
            }
            continue;
        }
        if ((s->n == 0) || (s->heap[0].t_us > t_end_us))
        {
            break;
        }
        csched_event_t e = heap_pop(s);
        s->now_us = e.t_us;
        int rc = call_action(e.action, e.t_us);
        Py_DECREF(e.action);
        if (rc != 0)
        {
            s->limit_us = -1;
            return NULL;
        }
    }
    s->limit_us = -1;
    s->now_us = t_end_us;
    Py_RETURN_NONE;
}

/**
 * @brief Read the two int arguments (t_us, prio) of next_is and nothing_due.
 * @return 0, or -1 with TypeError or OverflowError set
 *
 * Scaling and overflow behaviour: see as_i64.
 */
static int time_prio_args(PyObject *const *args, Py_ssize_t nargs, const char *name, int64_t *t_us,
                          int64_t *prio)
{
    if (nargs != 2)
    {
        PyErr_Format(PyExc_TypeError, "%s(t_us, prio) takes 2 arguments (%zd given)", name, nargs);
        return -1;
    }
    return ((as_i64(args[0], t_us) != 0) || (as_i64(args[1], prio) != 0)) ? -1 : 0;
}

/**
 * @brief next_is(t_us, prio): an event queued now at (t_us, prio) would be the next to run within
 *        the current run_until (see vtime.Scheduler.next_is).
 * @return True or False, or NULL with TypeError set
 *
 * Scaling and overflow behaviour: none.
 */
static PyObject *csched_next_is(csched_t *s, PyObject *const *args, Py_ssize_t nargs)
{
    int64_t t_us;
    int64_t prio;
    if (time_prio_args(args, nargs, "next_is", &t_us, &prio) != 0)
    {
        return NULL;
    }
    int next = (t_us <= s->limit_us) && (s->after == NULL)
               && ((s->n == 0) || (s->heap[0].t_us > t_us)
                   || ((s->heap[0].t_us == t_us) && (s->heap[0].prio > prio)));
    return PyBool_FromLong(next);
}

/**
 * @brief nothing_due(t_us, prio): no event is queued for t_us with priority prio or lower.
 * @return True or False, or NULL with TypeError set
 *
 * Scaling and overflow behaviour: none.
 */
static PyObject *csched_nothing_due(csched_t *s, PyObject *const *args, Py_ssize_t nargs)
{
    int64_t t_us;
    int64_t prio;
    if (time_prio_args(args, nargs, "nothing_due", &t_us, &prio) != 0)
    {
        return NULL;
    }
    int none = (s->n == 0) || (s->heap[0].t_us > t_us) || (s->heap[0].prio > prio);
    return PyBool_FromLong(none);
}

static PyObject *csched_get_now(csched_t *s, void *closure)
{
    (void)closure;
    return PyLong_FromLongLong((long long)s->now_us);
}

/** @brief now_us = v: the medium sets it when it runs an event inline (next_is). */
static int csched_set_now(csched_t *s, PyObject *v, void *closure)
{
    (void)closure;
    int64_t t_us;
    if (v == NULL)
    {
        PyErr_SetString(PyExc_AttributeError, "now_us cannot be deleted");
        return -1;
    }
    if (as_i64(v, &t_us) != 0)
    {
        return -1;
    }
    s->now_us = t_us;
    return 0;
}

static PyObject *csched_get_limit(csched_t *s, void *closure)
{
    (void)closure;
    return PyLong_FromLongLong((long long)s->limit_us);
}

/** @brief Cycle collector: visit every action held. */
static int csched_traverse(csched_t *s, visitproc visit, void *arg)
{
    for (Py_ssize_t i = 0; i < s->n; i++)
    {
        Py_VISIT(s->heap[i].action);
    }
    Py_VISIT(s->after);
    return 0;
}

/** @brief Cycle collector: drop every queued event (the heap's memory stays). */
static int csched_clear(csched_t *s)
{
    Py_ssize_t n = s->n;
    s->n = 0;
    for (Py_ssize_t i = 0; i < n; i++)
    {
        Py_CLEAR(s->heap[i].action);
    }
    Py_CLEAR(s->after);
    return 0;
}

static void csched_dealloc(csched_t *s)
{
    PyObject_GC_UnTrack(s);
    (void)csched_clear(s);
    PyMem_Free(s->heap);
    Py_TYPE(s)->tp_free((PyObject *)s);
}

/** @brief Scheduler(): empty, now_us 0, limit_us -1. */
static PyObject *csched_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    if ((PyTuple_GET_SIZE(args) != 0) || ((kwds != NULL) && (PyDict_GET_SIZE(kwds) != 0)))
    {
        PyErr_SetString(PyExc_TypeError, "Scheduler() takes no arguments");
        return NULL;
    }
    csched_t *s = (csched_t *)type->tp_alloc(type, 0);
    if (s != NULL)
    {
        s->heap = NULL;
        s->n = 0;
        s->cap = 0;
        s->next_key = 0;
        s->now_us = 0;
        s->limit_us = -1;
        s->after = NULL;
        s->after_us = 0;
    }
    return (PyObject *)s;
}

static PyMethodDef csched_methods[] = {
    {"at", (PyCFunction)(void (*)(void))csched_at, METH_FASTCALL, "at(t_us, action, prio=2)"},
    {"reserve", (PyCFunction)(void (*)(void))csched_reserve, METH_NOARGS, "reserve() -> key"},
    {"at_reserved", (PyCFunction)(void (*)(void))csched_at_reserved, METH_FASTCALL,
     "at_reserved(t_us, action, prio, key)"},
    {"after_instant", (PyCFunction)(void (*)(void))csched_after_instant, METH_O,
     "after_instant(action)"},
    {"run_until", (PyCFunction)(void (*)(void))csched_run_until, METH_O, "run_until(t_end_us)"},
    {"next_is", (PyCFunction)(void (*)(void))csched_next_is, METH_FASTCALL,
     "next_is(t_us, prio) -> bool"},
    {"nothing_due", (PyCFunction)(void (*)(void))csched_nothing_due, METH_FASTCALL,
     "nothing_due(t_us, prio) -> bool"},
    {NULL, NULL, 0, NULL}};

static PyGetSetDef csched_getset[] = {{"now_us", (getter)(void (*)(void))csched_get_now,
                                       (setter)(void (*)(void))csched_set_now, "virtual time, us",
                                       NULL},
                                      {"limit_us", (getter)(void (*)(void))csched_get_limit, NULL,
                                       "run_until's end while it runs, else -1", NULL},
                                      {NULL, NULL, NULL, NULL, NULL}};

/* PyVarObject_HEAD_INIT ends in its own comma: left as written */
/* clang-format off */
static PyTypeObject csched_type = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "_aseha_csched.Scheduler",
    .tp_basicsize = sizeof(csched_t),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC,
    .tp_doc = "vtime.Scheduler in C: the same methods, the same order of events",
    .tp_new = csched_new,
    .tp_dealloc = (destructor)(void (*)(void))csched_dealloc,
    .tp_traverse = (traverseproc)(void (*)(void))csched_traverse,
    .tp_clear = (inquiry)(void (*)(void))csched_clear,
    .tp_methods = csched_methods,
    .tp_getset = csched_getset,
};
/* clang-format on */

static struct PyModuleDef csched_module = {PyModuleDef_HEAD_INIT,
                                           "_aseha_csched",
                                           "vtime.Scheduler in C",
                                           -1,
                                           NULL,
                                           NULL,
                                           NULL,
                                           NULL,
                                           NULL};

PyMODINIT_FUNC PyInit__aseha_csched(void)
{
    if (PyType_Ready(&csched_type) < 0)
    {
        return NULL;
    }
    PyObject *m = PyModule_Create(&csched_module);
    if (m == NULL)
    {
        return NULL;
    }
    Py_INCREF(&csched_type);
    if (PyModule_AddObject(m, "Scheduler", (PyObject *)&csched_type) < 0)
    {
        Py_DECREF(&csched_type);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
