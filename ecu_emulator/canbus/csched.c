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
 * @brief Whether an event queued now at (t_us, prio) would be the next to run within the current
 *        run_until: t_us not beyond its end, no after-instant action pending, and nothing queued
 *        before (t_us, prio) (an event at t_us with the same priority was queued first).
 * @return 1 or 0
 *
 * Scaling and overflow behaviour: comparisons only.
 */
static int sched_next_is(const csched_t *s, int64_t t_us, int64_t prio)
{
    return (t_us <= s->limit_us) && (s->after == NULL)
           && ((s->n == 0) || (s->heap[0].t_us > t_us)
               || ((s->heap[0].t_us == t_us) && (s->heap[0].prio > prio)));
}

/**
 * @brief Whether no event is queued for t_us with priority prio or lower.
 * @return 1 or 0
 *
 * Scaling and overflow behaviour: comparisons only.
 */
static int sched_nothing_due(const csched_t *s, int64_t t_us, int64_t prio)
{
    return (s->n == 0) || (s->heap[0].t_us > t_us) || (s->heap[0].prio > prio);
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
    return PyBool_FromLong(sched_next_is(s, t_us, prio));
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
    return PyBool_FromLong(sched_nothing_due(s, t_us, prio));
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

/* ------------------------------------------------------------------------------------------
 * Timer: one re-armed timer on the C scheduler (vtime.Timer): arm(due_us) takes a new key each
 * time and queues an event only when none is queued; when that event comes before the newest
 * due time, it is queued again at it, with the newest key, here, without calling Python; at the
 * due time the action runs. The same events in the same order as queuing one event per arm and
 * letting only the newest act.
 * ---------------------------------------------------------------------------------------- */

typedef struct
{
    PyObject ob_base;
    csched_t *sched;  /**< the scheduler (strong) */
    PyObject *action; /**< called as action(t_us) at the due time (strong) */
    int64_t prio;     /**< the events' priority */
    int64_t due_us;   /**< the newest due time */
    int64_t key;      /**< the key reserved by the newest arm */
    int armed;        /**< an event of this timer is queued */
} ctimer_t;

static PyTypeObject ctimer_type;

/**
 * @brief arm(due_us): the action is due at due_us (the newest arm counts); its order among
 *        events at that time and priority is that of an event queued now (a key reserved now).
 * @return None, or NULL with TypeError, ValueError (a due time in the past, when an event must
 *         be queued) or MemoryError set
 *
 * Scaling and overflow behaviour: takes one key of the scheduler's counter per call.
 */
static PyObject *ctimer_arm(ctimer_t *tm, PyObject *arg)
{
    int64_t due;
    if (as_i64(arg, &due) != 0)
    {
        return NULL;
    }
    csched_t *s = tm->sched;
    if (s == NULL)
    {
        PyErr_SetString(PyExc_RuntimeError, "a cleared timer");
        return NULL;
    }
    tm->due_us = due;
    tm->key = s->next_key;
    s->next_key += 1;
    if (!tm->armed)
    {
        PyObject *r = queue_event(s, due, tm->prio, tm->key, (PyObject *)tm);
        if (r == NULL)
        {
            return NULL;
        }
        Py_DECREF(r);
        tm->armed = 1;
    }
    Py_RETURN_NONE;
}

/**
 * @brief The queued event (the scheduler calls the timer with t_us): queued again at the newest
 *        due time if that is later, else the action runs.
 * @return None or the action's result, or NULL with an exception set
 *
 * Scaling and overflow behaviour: none.
 */
static PyObject *ctimer_call(ctimer_t *tm, PyObject *args, PyObject *kwds)
{
    PyObject *arg;
    int64_t t_us;
    if ((kwds != NULL) && (PyDict_GET_SIZE(kwds) != 0))
    {
        PyErr_SetString(PyExc_TypeError, "a timer takes no keyword arguments");
        return NULL;
    }
    if (!PyArg_UnpackTuple(args, "Timer", 1, 1, &arg) || (as_i64(arg, &t_us) != 0))
    {
        return NULL;
    }
    if ((tm->sched == NULL) || (tm->action == NULL))
    {
        PyErr_SetString(PyExc_RuntimeError, "a cleared timer");
        return NULL;
    }
    if (tm->due_us > t_us)
    {
        return queue_event(tm->sched, tm->due_us, tm->prio, tm->key, (PyObject *)tm);
    }
    tm->armed = 0;
    return PyObject_CallOneArg(tm->action, arg);
}

static PyObject *ctimer_get_armed(ctimer_t *tm, void *closure)
{
    (void)closure;
    return PyBool_FromLong(tm->armed);
}

static PyObject *ctimer_get_due(ctimer_t *tm, void *closure)
{
    (void)closure;
    return PyLong_FromLongLong((long long)tm->due_us);
}

static int ctimer_traverse(ctimer_t *tm, visitproc visit, void *arg)
{
    Py_VISIT((PyObject *)tm->sched);
    Py_VISIT(tm->action);
    return 0;
}

static int ctimer_clear(ctimer_t *tm)
{
    PyObject *sched = (PyObject *)tm->sched;
    tm->sched = NULL;
    Py_XDECREF(sched);
    Py_CLEAR(tm->action);
    return 0;
}

static void ctimer_dealloc(ctimer_t *tm)
{
    PyObject_GC_UnTrack(tm);
    (void)ctimer_clear(tm);
    Py_TYPE(tm)->tp_free((PyObject *)tm);
}

/** @brief Timer(sched, action, prio): not armed. */
static PyObject *ctimer_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    PyObject *sched, *action;
    long long prio;
    static char *kwlist[] = {"sched", "action", "prio", NULL};
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O!OL", kwlist, &csched_type, &sched, &action,
                                     &prio))
    {
        return NULL;
    }
    ctimer_t *tm = (ctimer_t *)type->tp_alloc(type, 0);
    if (tm != NULL)
    {
        tm->sched = (csched_t *)Py_NewRef(sched);
        tm->action = Py_NewRef(action);
        tm->prio = (int64_t)prio;
    }
    return (PyObject *)tm;
}

static PyMethodDef ctimer_methods[] = {
    {"arm", (PyCFunction)(void (*)(void))ctimer_arm, METH_O, "arm(due_us)"}, {NULL, NULL, 0, NULL}};

static PyGetSetDef ctimer_getset[] = {
    {"armed", (getter)(void (*)(void))ctimer_get_armed, NULL, "an event is queued", NULL},
    {"due_us", (getter)(void (*)(void))ctimer_get_due, NULL, "the newest due time, us", NULL},
    {NULL, NULL, NULL, NULL, NULL}};

/* PyVarObject_HEAD_INIT ends in its own comma: left as written */
/* clang-format off */
static PyTypeObject ctimer_type = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "_aseha_csched.Timer",
    .tp_basicsize = sizeof(ctimer_t),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC,
    .tp_doc = "vtime.Timer on the C scheduler",
    .tp_new = ctimer_new,
    .tp_call = (ternaryfunc)(void (*)(void))ctimer_call,
    .tp_dealloc = (destructor)(void (*)(void))ctimer_dealloc,
    .tp_traverse = (traverseproc)(void (*)(void))ctimer_traverse,
    .tp_clear = (inquiry)(void (*)(void))ctimer_clear,
    .tp_methods = ctimer_methods,
    .tp_getset = ctimer_getset,
};
/* clang-format on */

/* ------------------------------------------------------------------------------------------
 * MediumCore: the hot part of vtime.CanMedium (transmit, arbitration, end of frame) on the C
 * scheduler. The Python CanMedium keeps everything else (ports, latency, fault pipelines,
 * foreign frames, listeners) and owns one core; the core calls back into it for what it does
 * not do itself:
 *   medium._end_of_frame(t_us, fid, data, sender, sof_us)  the end of a frame when a listener is
 *       attached, the interface needs a new message per frame, or the sender has more than one
 *       receiving port (the Python code, the same steps);
 *   medium._dispatch(frames, t_us), medium._read(node, port, got, fid, data, t_us, sof_us, [])
 *       a received frame that is not delivered at once, or a port holding other frames first.
 * Frame length: the C function bench_frame_bits of the host library (its address given), or a
 * Python callable (the reference, and any frame the C refuses: it raises the reference's error).
 * ---------------------------------------------------------------------------------------- */

#define CMEDIUM_PRIO_BUS     0 /* vtime.PRIO_BUS */
#define CMEDIUM_PRIO_DELIVER 1 /* vtime.PRIO_DELIVER */
#define CMEDIUM_TIMING_EXACT 0
#define CMEDIUM_TIMING_WORST 1
#define CMEDIUM_TIMING_IDEAL 2
#define CMEDIUM_MAX_SENDERS  16
#define CMEDIUM_STD_IDS      2048

/** bench_frame_bits (firmware/host/bench_can.h): bits on the wire, 0 for a refused frame. */
typedef uint32_t (*cmedium_bits_fn)(uint32_t frame_id, const uint8_t *data, uint32_t length);

/** One frame waiting in its controller. */
typedef struct
{
    int64_t fid;       /**< identifier */
    int64_t seq;       /**< queue order (ties of identifier) */
    PyObject *data;    /**< the payload, bytes; strong */
    Py_ssize_t sender; /**< index into senders */
    int64_t queued_us; /**< when it was queued */
} cmedium_frame_t;

/** A node that sends, and where its frames go when it has exactly one receiving port. */
typedef struct
{
    PyObject *name;    /**< node name (str); strong */
    PyObject *send;    /**< its port's bound send; strong */
    int has_pair;      /**< exactly one other port: the fields below are set */
    PyObject *rx_node; /**< the receiving node's name; strong */
    PyObject *rx_port; /**< its port; strong */
    PyObject *rx_recv; /**< its port's bound recv; strong */
    PyObject *handler; /**< its frame handler; strong */
    int rx_plain;      /**< its frames take no latency and no fault pipeline */
} cmedium_sender_t;

typedef struct
{
    PyObject ob_base;
    csched_t *sched;        /**< the C scheduler (a strong reference to it as an object) */
    PyObject *medium;       /**< the Python CanMedium; strong */
    PyObject *arbitrate_cb; /**< self._arbitrate, bound once; strong */
    PyObject *finish_cb;    /**< self._finish, bound once; strong */
    PyObject *bits_py;      /**< (fid, data) -> bits: the reference; strong */
    cmedium_bits_fn bits_c; /**< the C frame length (NULL: bits_py only) */
    PyObject *msg;          /**< the message refilled for send (NULL: a new one each frame) */
    PyObject *listeners;    /**< the medium's listener list; strong */
    PyObject *timeout;      /**< recv's timeout (a float); strong */
    int timing;             /**< CMEDIUM_TIMING_* */
    int64_t bitrate;        /**< bit/s, > 0 */
    cmedium_frame_t *pending;
    Py_ssize_t n_pending;
    Py_ssize_t cap_pending;
    int64_t next_seq;
    int busy; /**< a frame is on the wire or an arbitration is due */
    int on_wire;
    cmedium_frame_t wire; /**< the frame on the wire (queued_us: its start of frame) */
    cmedium_sender_t senders[CMEDIUM_MAX_SENDERS];
    Py_ssize_t n_senders;
    /* statistics (vtime.BusStats) */
    double busy_us;
    int64_t frames;
    int64_t max_wait_us;
    int64_t per_std_id[CMEDIUM_STD_IDS];
    uint16_t id_order[CMEDIUM_STD_IDS]; /**< identifiers in the order first seen */
    Py_ssize_t n_ids;
    PyObject *per_other_id; /**< dict for identifiers beyond 0x7FF; strong */
} cmedium_t;

static PyTypeObject cmedium_type;

/* attribute names, interned once */
static PyObject *s_timestamp, *s_arbitration_id, *s_data, *s_dlc, *s_end_of_frame, *s_dispatch,
    *s_read;

/**
 * @brief Whether frame a wins arbitration over frame b: lower identifier, then queued first.
 * @return 1 or 0
 *
 * Scaling and overflow behaviour: comparisons only.
 */
static int frame_before(const cmedium_frame_t *a, const cmedium_frame_t *b)
{
    int before;
    if (a->fid != b->fid)
    {
        before = (a->fid < b->fid) ? 1 : 0;
    }
    else
    {
        before = (a->seq < b->seq) ? 1 : 0;
    }
    return before;
}

/**
 * @brief Queue a frame in the arbitration heap; its data reference passes to the heap.
 * @return 0, or -1 with MemoryError set (the reference is then released)
 *
 * Scaling and overflow behaviour: the capacity doubles from 16 frames.
 */
static int pending_push(cmedium_t *m, cmedium_frame_t f)
{
    if (m->n_pending == m->cap_pending)
    {
        Py_ssize_t cap = (m->cap_pending > 0) ? (2 * m->cap_pending) : 16;
        cmedium_frame_t *grown = NULL;
        if ((size_t)cap <= ((size_t)PY_SSIZE_T_MAX / sizeof(cmedium_frame_t)))
        {
            grown = PyMem_Realloc(m->pending, (size_t)cap * sizeof(cmedium_frame_t));
        }
        if (grown == NULL)
        {
            Py_DECREF(f.data);
            PyErr_NoMemory();
            return -1;
        }
        m->pending = grown;
        m->cap_pending = cap;
    }
    Py_ssize_t i = m->n_pending;
    m->n_pending += 1;
    while (i > 0)
    {
        Py_ssize_t parent = (i - 1) / 2;
        if (!frame_before(&f, &m->pending[parent]))
        {
            break;
        }
        m->pending[i] = m->pending[parent];
        i = parent;
    }
    m->pending[i] = f;
    return 0;
}

/**
 * @brief Remove the arbitration winner (at least one frame pending); its data reference passes
 *        to the caller.
 *
 * Scaling and overflow behaviour: as heap_pop.
 */
static cmedium_frame_t pending_pop(cmedium_t *m)
{
    cmedium_frame_t top = m->pending[0];
    m->n_pending -= 1;
    Py_ssize_t n = m->n_pending;
    if (n > 0)
    {
        cmedium_frame_t last = m->pending[n];
        Py_ssize_t i = 0;
        for (;;)
        {
            Py_ssize_t c = (2 * i) + 1;
            if (c >= n)
            {
                break;
            }
            if (((c + 1) < n) && frame_before(&m->pending[c + 1], &m->pending[c]))
            {
                c += 1;
            }
            if (!frame_before(&m->pending[c], &last))
            {
                break;
            }
            m->pending[i] = m->pending[c];
            i = c;
        }
        m->pending[i] = last;
    }
    return top;
}

/**
 * @brief The index of sender ``name`` (a str), or -1 with KeyError set.
 *
 * Scaling and overflow behaviour: a linear search of at most CMEDIUM_MAX_SENDERS names, by
 * identity first (the nodes pass their interned NAME constants), then by value.
 */
static Py_ssize_t sender_index(cmedium_t *m, PyObject *name)
{
    for (Py_ssize_t i = 0; i < m->n_senders; i++)
    {
        if (m->senders[i].name == name)
        {
            return i;
        }
    }
    for (Py_ssize_t i = 0; i < m->n_senders; i++)
    {
        int eq = PyObject_RichCompareBool(m->senders[i].name, name, Py_EQ);
        if (eq < 0)
        {
            return -1;
        }
        if (eq == 1)
        {
            return i;
        }
    }
    PyErr_SetObject(PyExc_KeyError, name);
    return -1;
}

/** @brief Drop every reference a sender entry holds (the entry stays, cleared). */
static void sender_clear(cmedium_sender_t *e)
{
    Py_CLEAR(e->name);
    Py_CLEAR(e->send);
    Py_CLEAR(e->rx_node);
    Py_CLEAR(e->rx_port);
    Py_CLEAR(e->rx_recv);
    Py_CLEAR(e->handler);
    e->has_pair = 0;
    e->rx_plain = 0;
}

/**
 * @brief set_sender(name, send, pair): what the end of a frame of ``name`` does. ``send`` is its
 *        port's bound send; ``pair`` is None (more than one receiving port: the Python end of
 *        frame) or (node, port, port.recv, handler, plain).
 * @return None, or NULL with TypeError (a bad pair) or RuntimeError (too many senders) set
 *
 * Scaling and overflow behaviour: at most CMEDIUM_MAX_SENDERS senders.
 */
static PyObject *cmedium_set_sender(cmedium_t *m, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 3)
    {
        return PyErr_Format(PyExc_TypeError,
                            "set_sender(name, send, pair) takes 3 arguments (%zd given)", nargs);
    }
    PyObject *pair = args[2];
    if ((pair != Py_None) && (!PyTuple_Check(pair) || (PyTuple_GET_SIZE(pair) != 5)))
    {
        PyErr_SetString(PyExc_TypeError, "pair must be None or (node, port, recv, handler, plain)");
        return NULL;
    }
    int plain = 0;
    if (pair != Py_None)
    {
        plain = PyObject_IsTrue(PyTuple_GET_ITEM(pair, 4));
        if (plain < 0)
        {
            return NULL;
        }
    }
    Py_ssize_t i = -1;
    for (Py_ssize_t k = 0; k < m->n_senders; k++)
    {
        int eq = PyObject_RichCompareBool(m->senders[k].name, args[0], Py_EQ);
        if (eq < 0)
        {
            return NULL;
        }
        if (eq == 1)
        {
            i = k;
            break;
        }
    }
    if (i < 0)
    {
        if (m->n_senders == CMEDIUM_MAX_SENDERS)
        {
            PyErr_SetString(PyExc_RuntimeError, "the C medium takes at most 16 nodes");
            return NULL;
        }
        i = m->n_senders;
        m->n_senders += 1;
    }
    cmedium_sender_t *e = &m->senders[i];
    sender_clear(e);
    Py_INCREF(args[0]);
    e->name = args[0];
    Py_INCREF(args[1]);
    e->send = args[1];
    if (pair != Py_None)
    {
        e->has_pair = 1;
        e->rx_plain = plain;
        e->rx_node = Py_NewRef(PyTuple_GET_ITEM(pair, 0));
        e->rx_port = Py_NewRef(PyTuple_GET_ITEM(pair, 1));
        e->rx_recv = Py_NewRef(PyTuple_GET_ITEM(pair, 2));
        e->handler = Py_NewRef(PyTuple_GET_ITEM(pair, 3));
    }
    Py_RETURN_NONE;
}

/**
 * @brief Set the scheduler's after-instant action to the arbitration
 * (vtime.Scheduler.after_instant).
 * @return 0, or -1 with RuntimeError set if one is already pending
 *
 * Scaling and overflow behaviour: none.
 */
static int arm_arbitration(cmedium_t *m)
{
    csched_t *s = m->sched;
    if (s->after != NULL)
    {
        PyErr_SetString(PyExc_RuntimeError, "an after-instant action is already pending");
        return -1;
    }
    s->after = Py_NewRef(m->arbitrate_cb);
    s->after_us = s->now_us;
    return 0;
}

/**
 * @brief transmit(sender, arbitration_id, data): queue a frame in ``sender``'s controller at the
 *        current virtual time (vtime.CanMedium.transmit).
 * @return None, or NULL with KeyError (an unknown sender), TypeError (data not bytes-like, an id
 *         not an int), OverflowError or RuntimeError set
 *
 * Scaling and overflow behaviour: the identifier is an int64_t; one the C frame length refuses
 * (beyond 0x7FF, negative) goes to the reference's frame length at arbitration, which raises.
 */
static PyObject *cmedium_transmit(cmedium_t *m, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 3)
    {
        return PyErr_Format(PyExc_TypeError,
                            "transmit(sender, arbitration_id, data) takes 3 arguments (%zd given)",
                            nargs);
    }
    if ((m->sched == NULL) || (m->arbitrate_cb == NULL))
    {
        PyErr_SetString(PyExc_RuntimeError, "transmit on a medium that is shut down");
        return NULL;
    }
    Py_ssize_t sender = sender_index(m, args[0]);
    if (sender < 0)
    {
        return NULL;
    }
    cmedium_frame_t f;
    if (as_i64(args[1], &f.fid) != 0)
    {
        return NULL;
    }
    if (PyBytes_CheckExact(args[2]))
    {
        f.data = Py_NewRef(args[2]);
    }
    else
    {
        f.data = PyBytes_FromObject(args[2]);
        if (f.data == NULL)
        {
            return NULL;
        }
    }
    f.seq = m->next_seq;
    m->next_seq += 1;
    f.sender = sender;
    f.queued_us = m->sched->now_us;
    if (pending_push(m, f) != 0)
    {
        return NULL;
    }
    if (!m->busy)
    {
        m->busy = 1;
        if (arm_arbitration(m) != 0)
        {
            return NULL;
        }
    }
    Py_RETURN_NONE;
}

/**
 * @brief Bits frame f occupies the bus for (vtime.frame_bits_on_wire): worst-case stuffing for
 *        the ``worst`` timing (bits_py), else the C frame length, else (no C, or a frame it
 *        refuses) bits_py.
 * @return 0 with *bits set, or -1 with bits_py's exception set
 *
 * Scaling and overflow behaviour: bits_py's result must fit an int64_t.
 */
static int frame_length(cmedium_t *m, const cmedium_frame_t *f, int64_t *bits)
{
    if ((m->timing != CMEDIUM_TIMING_WORST) && (m->bits_c != NULL) && (f->fid >= 0)
        && (f->fid <= 0x7FF))
    {
        uint32_t n = m->bits_c((uint32_t)f->fid, (const uint8_t *)PyBytes_AS_STRING(f->data),
                               (uint32_t)PyBytes_GET_SIZE(f->data));
        if (n != 0u)
        {
            *bits = (int64_t)n;
            return 0;
        }
    }
    PyObject *fid = PyLong_FromLongLong((long long)f->fid);
    if (fid == NULL)
    {
        return -1;
    }
    PyObject *call_args[2] = {fid, f->data};
    PyObject *r = PyObject_Vectorcall(m->bits_py, call_args, 2, NULL);
    Py_DECREF(fid);
    if (r == NULL)
    {
        return -1;
    }
    int rc = as_i64(r, bits);
    Py_DECREF(r);
    return rc;
}

static PyObject *end_of_frame(cmedium_t *m, int64_t t_us);

/**
 * @brief _arbitrate(t_us): the bus is idle; the pending frame with the lowest identifier wins
 *        and is transmitted (vtime.CanMedium._arbitrate). Its end runs at once when it would be
 *        the next event of the current run_until (next_is), else it is queued at PRIO_BUS.
 * @return None, or NULL with an exception of the frame length or of the end of frame set
 *
 * Scaling and overflow behaviour: bits * 1e6 / bitrate in double (as Python's int * float / int);
 * the duration bits * 1000000 // bitrate in int64_t (bits < 2^32: no overflow).
 */
static PyObject *cmedium_arbitrate(cmedium_t *m, PyObject *arg)
{
    int64_t t_us;
    if (as_i64(arg, &t_us) != 0)
    {
        return NULL;
    }
    if (m->n_pending == 0)
    {
        m->busy = 0;
        Py_RETURN_NONE;
    }
    if ((m->sched == NULL) || (m->bits_py == NULL) || (m->finish_cb == NULL))
    {
        PyErr_SetString(PyExc_RuntimeError, "arbitration on a medium that is shut down");
        return NULL;
    }
    cmedium_frame_t f = pending_pop(m);
    int64_t wait = t_us - f.queued_us;
    if (wait > m->max_wait_us)
    {
        m->max_wait_us = wait;
    }
    int64_t bits;
    if (frame_length(m, &f, &bits) != 0)
    {
        Py_DECREF(f.data);
        return NULL;
    }
    m->busy_us += ((double)bits * 1e6) / (double)m->bitrate;
    f.queued_us = t_us; /* the wire keeps its start of frame here */
    m->wire = f;
    m->on_wire = 1;
    int64_t end = (m->timing == CMEDIUM_TIMING_IDEAL) ? t_us
                                                      : (t_us + ((bits * 1000000) / m->bitrate));
    csched_t *s = m->sched;
    if (sched_next_is(s, end, CMEDIUM_PRIO_BUS))
    {
        s->now_us = end;
        return end_of_frame(m, end);
    }
    if (heap_push(s, end, CMEDIUM_PRIO_BUS, s->next_key, m->finish_cb) != 0)
    {
        return NULL;
    }
    s->next_key += 1;
    Py_RETURN_NONE;
}

/**
 * @brief Count one frame on the bus (BusStats.frames and per_id).
 * @return 0, or -1 with an exception set (the dict of identifiers beyond 0x7FF)
 *
 * Scaling and overflow behaviour: int64_t counts.
 */
static int count_frame(cmedium_t *m, int64_t fid)
{
    m->frames += 1;
    if ((fid >= 0) && (fid < CMEDIUM_STD_IDS))
    {
        if (m->per_std_id[fid] == 0)
        {
            m->id_order[m->n_ids] = (uint16_t)fid;
            m->n_ids += 1;
        }
        m->per_std_id[fid] += 1;
        return 0;
    }
    if (m->per_other_id == NULL)
    {
        PyErr_SetString(PyExc_RuntimeError, "a frame counted on a cleared medium");
        return -1;
    }
    PyObject *key = PyLong_FromLongLong((long long)fid);
    if (key == NULL)
    {
        return -1;
    }
    PyObject *old = PyDict_GetItemWithError(m->per_other_id, key);
    long long n = 0;
    if (old != NULL)
    {
        n = PyLong_AsLongLong(old);
    }
    int rc = -1;
    if (!PyErr_Occurred())
    {
        PyObject *v = PyLong_FromLongLong(n + 1);
        if (v != NULL)
        {
            rc = PyDict_SetItem(m->per_other_id, key, v);
            Py_DECREF(v);
        }
    }
    Py_DECREF(key);
    return rc;
}

/**
 * @brief Set the refilled message's fields for frame (fid, data) ending at t_us, as
 *        CanMedium._finish does: timestamp t_us * 1e-6, arbitration_id, data (a new bytearray),
 *        dlc.
 * @return 0, or -1 with an exception set
 *
 * Scaling and overflow behaviour: the timestamp is the double t_us * 1e-6.
 */
static int refill(cmedium_t *m, int64_t t_us, PyObject *fid, PyObject *data)
{
    PyObject *ts = PyFloat_FromDouble((double)t_us * 1e-6);
    PyObject *buf = PyByteArray_FromObject(data);
    PyObject *dlc = PyLong_FromSsize_t(PyBytes_GET_SIZE(data));
    int rc = -1;
    if ((ts != NULL) && (buf != NULL) && (dlc != NULL))
    {
        if ((PyObject_SetAttr(m->msg, s_timestamp, ts) == 0)
            && (PyObject_SetAttr(m->msg, s_arbitration_id, fid) == 0)
            && (PyObject_SetAttr(m->msg, s_data, buf) == 0)
            && (PyObject_SetAttr(m->msg, s_dlc, dlc) == 0))
        {
            rc = 0;
        }
    }
    Py_XDECREF(ts);
    Py_XDECREF(buf);
    Py_XDECREF(dlc);
    return rc;
}

/**
 * @brief Whether ``got`` (a received message, not None) is frame (fid, data).
 * @return 1, 0, or -1 with an exception set
 *
 * Scaling and overflow behaviour: Python's == on the identifier and the data.
 */
static int is_frame(PyObject *got, PyObject *fid, PyObject *data)
{
    PyObject *gid = PyObject_GetAttr(got, s_arbitration_id);
    if (gid == NULL)
    {
        return -1;
    }
    int eq = PyObject_RichCompareBool(gid, fid, Py_EQ);
    Py_DECREF(gid);
    if (eq != 1)
    {
        return eq;
    }
    PyObject *gdata = PyObject_GetAttr(got, s_data);
    if (gdata == NULL)
    {
        return -1;
    }
    eq = PyObject_RichCompareBool(gdata, data, Py_EQ);
    Py_DECREF(gdata);
    return eq;
}

/**
 * @brief The frame's trip through python-can to its one receiver (the sender has a pair, a
 *        message to refill and no listener): send, count, recv, then the handler at once when
 *        the receiver takes its frames plain and nothing is due before a delivery, else
 *        medium._dispatch; a port holding something else first goes through medium._read.
 * @return 0, or -1 with an exception set
 *
 * Scaling and overflow behaviour: none beyond count_frame.
 */
static int pair_trip(cmedium_t *m, const cmedium_sender_t *e, int64_t t_us, int64_t fid_value,
                     PyObject *fid, PyObject *data, PyObject *t, PyObject *sof)
{
    if (refill(m, t_us, fid, data) != 0)
    {
        return -1;
    }
    PyObject *r = PyObject_CallOneArg(e->send, m->msg);
    if (r == NULL)
    {
        return -1;
    }
    Py_DECREF(r);
    if (count_frame(m, fid_value) != 0)
    {
        return -1;
    }
    PyObject *got = PyObject_CallOneArg(e->rx_recv, m->timeout);
    if (got == NULL)
    {
        return -1;
    }
    int ours = 0;
    if (got != Py_None)
    {
        ours = is_frame(got, fid, data);
    }
    int rc = -1;
    if (ours == 1)
    {
        if (e->rx_plain && sched_nothing_due(m->sched, t_us, CMEDIUM_PRIO_DELIVER))
        {
            PyObject *hargs[3] = {t, got, sof};
            r = PyObject_Vectorcall(e->handler, hargs, 3, NULL);
        }
        else
        {
            PyObject *frames = Py_BuildValue("[(OOO)]", e->rx_node, got, sof);
            r = (frames == NULL)
                    ? NULL
                    : PyObject_CallMethodObjArgs(m->medium, s_dispatch, frames, t, NULL);
            Py_XDECREF(frames);
        }
    }
    else if (ours == 0)
    {
        PyObject *into = PyList_New(0);
        PyObject *frames = (into == NULL)
                               ? NULL
                               : PyObject_CallMethodObjArgs(m->medium, s_read, e->rx_node,
                                                            e->rx_port, got, fid, data, t, sof,
                                                            into, NULL);
        Py_XDECREF(into);
        r = (frames == NULL) ? NULL
                             : PyObject_CallMethodObjArgs(m->medium, s_dispatch, frames, t, NULL);
        Py_XDECREF(frames);
    }
    else
    {
        r = NULL;
    }
    Py_DECREF(got);
    if (r != NULL)
    {
        Py_DECREF(r);
        rc = 0;
    }
    return rc;
}

/**
 * @brief The end of the frame on the wire at t_us (vtime.CanMedium._finish): through python-can
 *        to the receivers, then the next arbitration if frames are waiting, else the bus is idle.
 * @return None, or NULL with the exception of a send, a recv or a handler set (the run stops)
 *
 * Scaling and overflow behaviour: none.
 */
static PyObject *end_of_frame(cmedium_t *m, int64_t t_us)
{
    if (!m->on_wire)
    {
        PyErr_SetString(PyExc_RuntimeError, "end of frame with no frame on the wire");
        return NULL;
    }
    cmedium_frame_t f = m->wire; /* its data reference passes to this call */
    m->on_wire = 0;
    if ((f.sender >= m->n_senders) || (m->medium == NULL) || (m->listeners == NULL))
    {
        Py_DECREF(f.data);
        PyErr_SetString(PyExc_RuntimeError, "end of frame on a medium that is shut down");
        return NULL;
    }
    const cmedium_sender_t *e = &m->senders[f.sender];
    PyObject *t = PyLong_FromLongLong((long long)t_us);
    PyObject *fid = PyLong_FromLongLong((long long)f.fid);
    PyObject *sof = PyLong_FromLongLong((long long)f.queued_us);
    int rc = -1;
    if ((t != NULL) && (fid != NULL) && (sof != NULL))
    {
        if ((m->msg == NULL) || (PyList_GET_SIZE(m->listeners) > 0) || !e->has_pair)
        {
            PyObject *r = PyObject_CallMethodObjArgs(m->medium, s_end_of_frame, t, fid, f.data,
                                                     e->name, sof, NULL);
            if (r != NULL)
            {
                Py_DECREF(r);
                rc = 0;
            }
        }
        else
        {
            rc = pair_trip(m, e, t_us, f.fid, fid, f.data, t, sof);
        }
    }
    Py_XDECREF(t);
    Py_XDECREF(fid);
    Py_XDECREF(sof);
    Py_DECREF(f.data);
    if (rc != 0)
    {
        return NULL;
    }
    if (m->n_pending > 0)
    {
        if (arm_arbitration(m) != 0)
        {
            return NULL;
        }
    }
    else
    {
        m->busy = 0;
    }
    Py_RETURN_NONE;
}

/** @brief _finish(t_us): the queued end-of-frame event. */
static PyObject *cmedium_finish(cmedium_t *m, PyObject *arg)
{
    int64_t t_us;
    if (as_i64(arg, &t_us) != 0)
    {
        return NULL;
    }
    return end_of_frame(m, t_us);
}

/** @brief count(fid): count a frame ended through medium._end_of_frame. */
static PyObject *cmedium_count(cmedium_t *m, PyObject *arg)
{
    int64_t fid;
    if ((as_i64(arg, &fid) != 0) || (count_frame(m, fid) != 0))
    {
        return NULL;
    }
    Py_RETURN_NONE;
}

/** @brief per_id(): {identifier: frames}, in the order first seen (BusStats.per_id). */
static PyObject *cmedium_per_id(cmedium_t *m, PyObject *unused)
{
    (void)unused;
    PyObject *d = PyDict_New();
    if (d == NULL)
    {
        return NULL;
    }
    for (Py_ssize_t i = 0; i < m->n_ids; i++)
    {
        uint16_t fid = m->id_order[i];
        PyObject *k = PyLong_FromLong((long)fid);
        PyObject *v = PyLong_FromLongLong((long long)m->per_std_id[fid]);
        int rc = ((k != NULL) && (v != NULL)) ? PyDict_SetItem(d, k, v) : -1;
        Py_XDECREF(k);
        Py_XDECREF(v);
        if (rc != 0)
        {
            Py_DECREF(d);
            return NULL;
        }
    }
    if ((m->per_other_id != NULL) && (PyDict_Update(d, m->per_other_id) != 0))
    {
        Py_DECREF(d);
        return NULL;
    }
    return d;
}

static PyObject *cmedium_get_busy_us(cmedium_t *m, void *closure)
{
    (void)closure;
    return PyFloat_FromDouble(m->busy_us);
}

static PyObject *cmedium_get_frames(cmedium_t *m, void *closure)
{
    (void)closure;
    return PyLong_FromLongLong((long long)m->frames);
}

static PyObject *cmedium_get_max_wait(cmedium_t *m, void *closure)
{
    (void)closure;
    return PyLong_FromLongLong((long long)m->max_wait_us);
}

static PyObject *cmedium_get_pending(cmedium_t *m, void *closure)
{
    (void)closure;
    return PyLong_FromSsize_t(m->n_pending);
}

static int cmedium_traverse(cmedium_t *m, visitproc visit, void *arg)
{
    Py_VISIT((PyObject *)m->sched);
    Py_VISIT(m->medium);
    Py_VISIT(m->arbitrate_cb);
    Py_VISIT(m->finish_cb);
    Py_VISIT(m->bits_py);
    Py_VISIT(m->msg);
    Py_VISIT(m->listeners);
    Py_VISIT(m->timeout);
    Py_VISIT(m->per_other_id);
    for (Py_ssize_t i = 0; i < m->n_pending; i++)
    {
        Py_VISIT(m->pending[i].data);
    }
    if (m->on_wire)
    {
        Py_VISIT(m->wire.data);
    }
    for (Py_ssize_t i = 0; i < m->n_senders; i++)
    {
        const cmedium_sender_t *e = &m->senders[i];
        Py_VISIT(e->name);
        Py_VISIT(e->send);
        Py_VISIT(e->rx_node);
        Py_VISIT(e->rx_port);
        Py_VISIT(e->rx_recv);
        Py_VISIT(e->handler);
    }
    return 0;
}

/** @brief Drop every reference (also close(): the medium's shutdown breaks its cycles). */
static int cmedium_clear(cmedium_t *m)
{
    PyObject *sched = (PyObject *)m->sched;
    m->sched = NULL;
    Py_XDECREF(sched);
    Py_CLEAR(m->medium);
    Py_CLEAR(m->arbitrate_cb);
    Py_CLEAR(m->finish_cb);
    Py_CLEAR(m->bits_py);
    Py_CLEAR(m->msg);
    Py_CLEAR(m->listeners);
    Py_CLEAR(m->timeout);
    Py_CLEAR(m->per_other_id);
    Py_ssize_t n = m->n_pending;
    m->n_pending = 0;
    for (Py_ssize_t i = 0; i < n; i++)
    {
        Py_CLEAR(m->pending[i].data);
    }
    if (m->on_wire)
    {
        m->on_wire = 0;
        Py_CLEAR(m->wire.data);
    }
    n = m->n_senders;
    m->n_senders = 0;
    for (Py_ssize_t i = 0; i < n; i++)
    {
        sender_clear(&m->senders[i]);
    }
    return 0;
}

/**
 * @brief close(): drop the senders (their ports, receivers and handlers) at the medium's
 *        shutdown; the figures stay readable. A frame that ends after it raises RuntimeError.
 * @return None
 *
 * Scaling and overflow behaviour: none.
 */
static PyObject *cmedium_close(cmedium_t *m, PyObject *unused)
{
    (void)unused;
    Py_ssize_t n = m->n_senders;
    m->n_senders = 0;
    for (Py_ssize_t i = 0; i < n; i++)
    {
        sender_clear(&m->senders[i]);
    }
    Py_RETURN_NONE;
}

static void cmedium_dealloc(cmedium_t *m)
{
    PyObject_GC_UnTrack(m);
    (void)cmedium_clear(m);
    PyMem_Free(m->pending);
    Py_TYPE(m)->tp_free((PyObject *)m);
}

/**
 * @brief MediumCore(sched, medium, timing, bitrate, bits_address, bits_py, msg, listeners,
 *        recv_timeout): ``sched`` a C Scheduler; ``timing`` 0 exact, 1 worst, 2 ideal;
 *        ``bits_address`` the address of bench_frame_bits (0: none); ``msg`` the message to
 *        refill (None: the Python end of frame builds one per frame).
 * @return the core, or NULL with TypeError or ValueError set
 *
 * Scaling and overflow behaviour: the bitrate must be positive.
 */
static PyObject *cmedium_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    PyObject *sched, *medium, *bits_py, *msg, *listeners;
    int timing;
    long long bitrate;
    unsigned long long bits_address;
    double timeout;
    static char *kwlist[] = {"sched",   "medium", "timing",    "bitrate",      "bits_address",
                             "bits_py", "msg",    "listeners", "recv_timeout", NULL};
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O!OiLKOOO!d", kwlist, &csched_type, &sched,
                                     &medium, &timing, &bitrate, &bits_address, &bits_py, &msg,
                                     &PyList_Type, &listeners, &timeout))
    {
        return NULL;
    }
    if ((timing < CMEDIUM_TIMING_EXACT) || (timing > CMEDIUM_TIMING_IDEAL) || (bitrate <= 0))
    {
        PyErr_SetString(PyExc_ValueError, "timing must be 0, 1 or 2 and the bitrate positive");
        return NULL;
    }
    cmedium_t *m = (cmedium_t *)type->tp_alloc(type, 0); /* zero-filled */
    if (m == NULL)
    {
        return NULL;
    }
    m->sched = (csched_t *)Py_NewRef(sched);
    m->medium = Py_NewRef(medium);
    m->bits_py = Py_NewRef(bits_py);
    m->bits_c = (bits_address != 0u) ? (cmedium_bits_fn)(uintptr_t)bits_address : NULL;
    m->msg = (msg != Py_None) ? Py_NewRef(msg) : NULL;
    m->listeners = Py_NewRef(listeners);
    m->timeout = PyFloat_FromDouble(timeout);
    m->timing = timing;
    m->bitrate = (int64_t)bitrate;
    m->per_other_id = PyDict_New();
    m->arbitrate_cb = PyObject_GetAttrString((PyObject *)m, "_arbitrate");
    m->finish_cb = PyObject_GetAttrString((PyObject *)m, "_finish");
    if ((m->timeout == NULL) || (m->per_other_id == NULL) || (m->arbitrate_cb == NULL)
        || (m->finish_cb == NULL))
    {
        Py_DECREF(m);
        return NULL;
    }
    return (PyObject *)m;
}

static PyMethodDef cmedium_methods[] = {
    {"transmit", (PyCFunction)(void (*)(void))cmedium_transmit, METH_FASTCALL,
     "transmit(sender, arbitration_id, data)"},
    {"set_sender", (PyCFunction)(void (*)(void))cmedium_set_sender, METH_FASTCALL,
     "set_sender(name, send, pair)"},
    {"_arbitrate", (PyCFunction)(void (*)(void))cmedium_arbitrate, METH_O, "_arbitrate(t_us)"},
    {"_finish", (PyCFunction)(void (*)(void))cmedium_finish, METH_O, "_finish(t_us)"},
    {"count", (PyCFunction)(void (*)(void))cmedium_count, METH_O, "count(fid)"},
    {"per_id", (PyCFunction)(void (*)(void))cmedium_per_id, METH_NOARGS, "per_id() -> dict"},
    {"close", (PyCFunction)(void (*)(void))cmedium_close, METH_NOARGS,
     "close(): drop every reference"},
    {NULL, NULL, 0, NULL}};

static PyGetSetDef cmedium_getset[] = {
    {"busy_us", (getter)(void (*)(void))cmedium_get_busy_us, NULL, "bus busy time, us", NULL},
    {"frames", (getter)(void (*)(void))cmedium_get_frames, NULL, "frames on the bus", NULL},
    {"max_wait_us", (getter)(void (*)(void))cmedium_get_max_wait, NULL,
     "longest arbitration wait, us", NULL},
    {"pending", (getter)(void (*)(void))cmedium_get_pending, NULL,
     "frames waiting in the controllers", NULL},
    {NULL, NULL, NULL, NULL, NULL}};

/* clang-format off */
static PyTypeObject cmedium_type = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "_aseha_csched.MediumCore",
    .tp_basicsize = sizeof(cmedium_t),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC,
    .tp_doc = "the hot part of vtime.CanMedium on the C scheduler",
    .tp_new = cmedium_new,
    .tp_dealloc = (destructor)(void (*)(void))cmedium_dealloc,
    .tp_traverse = (traverseproc)(void (*)(void))cmedium_traverse,
    .tp_clear = (inquiry)(void (*)(void))cmedium_clear,
    .tp_methods = cmedium_methods,
    .tp_getset = cmedium_getset,
};
/* clang-format on */

static struct PyModuleDef csched_module = {
    PyModuleDef_HEAD_INIT,
    "_aseha_csched",
    "vtime.Scheduler and the hot part of vtime.CanMedium in C",
    -1,
    NULL,
    NULL,
    NULL,
    NULL,
    NULL};

/** @brief Intern one attribute name. */
static int intern(PyObject **slot, const char *name)
{
    *slot = PyUnicode_InternFromString(name);
    return (*slot == NULL) ? -1 : 0;
}

PyMODINIT_FUNC PyInit__aseha_csched(void)
{
    if ((PyType_Ready(&csched_type) < 0) || (PyType_Ready(&cmedium_type) < 0)
        || (PyType_Ready(&ctimer_type) < 0))
    {
        return NULL;
    }
    if ((intern(&s_timestamp, "timestamp") != 0)
        || (intern(&s_arbitration_id, "arbitration_id") != 0) || (intern(&s_data, "data") != 0)
        || (intern(&s_dlc, "dlc") != 0) || (intern(&s_end_of_frame, "_end_of_frame") != 0)
        || (intern(&s_dispatch, "_dispatch") != 0) || (intern(&s_read, "_read") != 0))
    {
        return NULL;
    }
    PyObject *m = PyModule_Create(&csched_module);
    if (m == NULL)
    {
        return NULL;
    }
    if ((PyModule_AddObjectRef(m, "Scheduler", (PyObject *)&csched_type) < 0)
        || (PyModule_AddObjectRef(m, "MediumCore", (PyObject *)&cmedium_type) < 0)
        || (PyModule_AddObjectRef(m, "Timer", (PyObject *)&ctimer_type) < 0))
    {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
