/* The anchor foot-friction model (world/foot_friction.py) for every robot of a
 * world in one call per substep, through Bullet's C API inside PyBullet's own
 * module: the same commands PyBullet's getContactPoints, getLinkStates and
 * applyExternalForce send, with no Python objects made per substep.
 *
 * It gives the same numbers as the Python model, bit for bit (the arithmetic is
 * written in the same order; compile without floating-point contraction), and
 * tests/unit/test_world_foot_friction_c.py checks that on whole trots. The
 * physics client's handle is PyBullet's static table entry: world/anchor_c.py
 * finds the table's offset in the module's symbol table and checks the handle
 * before using it; where any of this fails the world uses the Python model.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <dlfcn.h>
#include <math.h>
#include <string.h>

#define N_FEET 4
#define MAX_CONTACTS 64
#define MU_CACHE 64

/* --- the parts of Bullet's C API used here (examples/SharedMemory/PhysicsClientC_API.h) */
typedef void* b3Client;
typedef void* b3Command;
typedef void* b3Status;

struct b3ContactPointData {
    int m_contactFlags;
    int m_bodyUniqueIdA;
    int m_bodyUniqueIdB;
    int m_linkIndexA;
    int m_linkIndexB;
    double m_positionOnAInWS[3];
    double m_positionOnBInWS[3];
    double m_contactNormalOnBInWS[3];
    double m_contactDistance;
    double m_normalForce;
    double m_linearFrictionForce1;
    double m_linearFrictionForce2;
    double m_linearFrictionDirection1[3];
    double m_linearFrictionDirection2[3];
};
struct b3ContactInformation {
    int m_numContactPoints;
    struct b3ContactPointData* m_contactPointData;
};
struct b3LinkState {
    double m_worldPosition[3];
    double m_worldOrientation[4];
    double m_localInertialPosition[3];
    double m_localInertialOrientation[4];
    double m_worldLinkFramePosition[3];
    double m_worldLinkFrameOrientation[4];
    double m_worldLinearVelocity[3];
    double m_worldAngularVelocity[3];
    double m_worldAABBMin[3];
    double m_worldAABBMax[3];
};
#define EF_WORLD_FRAME 2

typedef struct {
    int (*can_submit)(b3Client);
    b3Status (*submit)(b3Client, b3Command);
    int (*status_type)(b3Status);
    int (*num_bodies)(b3Client);
    b3Command (*contacts_init)(b3Client);
    void (*contacts_body_a)(b3Command, int);
    void (*contacts_get)(b3Client, struct b3ContactInformation*);
    b3Command (*state_init)(b3Client, int);
    int (*state_link_velocity)(b3Command, int);
    int (*state_actual)(b3Status, int*, int*, int*, const double**, const double**, const double**, const double**);
    int (*link_state)(b3Client, b3Status, int, struct b3LinkState*);
    b3Command (*force_init)(b3Client);
    void (*force_add)(b3Command, int, int, const double*, const double*, int);
} Api;

static Api api;
static int api_ready = 0;

static int load_api(const char* so_path) {
    void* lib = dlopen(so_path, RTLD_NOW | RTLD_NOLOAD);
    if (!lib) {
        PyErr_Format(PyExc_RuntimeError, "pybullet's module %s is not loaded: %s", so_path, dlerror());
        return -1;
    }
#define SYM(field, name) \
    if (!(*(void**)&api.field = dlsym(lib, name))) { \
        PyErr_Format(PyExc_RuntimeError, "pybullet's module has no %s", name); \
        return -1; \
    }
    SYM(can_submit, "b3CanSubmitCommand")
    SYM(submit, "b3SubmitClientCommandAndWaitStatus")
    SYM(status_type, "b3GetStatusType")
    SYM(num_bodies, "b3GetNumBodies")
    SYM(contacts_init, "b3InitRequestContactPointInformation")
    SYM(contacts_body_a, "b3SetContactFilterBodyA")
    SYM(contacts_get, "b3GetContactPointInformation")
    SYM(state_init, "b3RequestActualStateCommandInit")
    SYM(state_link_velocity, "b3RequestActualStateCommandComputeLinkVelocity")
    SYM(state_actual, "b3GetStatusActualState")
    SYM(link_state, "b3GetLinkState")
    SYM(force_init, "b3ApplyExternalForceCommandInit")
    SYM(force_add, "b3ApplyExternalForce")
#undef SYM
    api_ready = 1;
    return 0;
}

/* --- Feet: one robot's anchors, last forces and gains (AnchorFriction's state) */
typedef struct {
    PyObject_HEAD
    int body;
    int links[N_FEET];          /* each leg's foot link */
    double k, d;
    double gain[N_FEET];
    int has_anchor[N_FEET];
    double anchor[N_FEET][3];
    int has_last[N_FEET];
    double last[N_FEET][3];
} Feet;

static PyObject* vec_or_none(int has, const double* v) {
    if (!has) Py_RETURN_NONE;
    return Py_BuildValue("(ddd)", v[0], v[1], v[2]);
}

static PyObject* list_of(const int* has, double (*v)[3]) {
    PyObject* out = PyList_New(N_FEET);
    if (!out) return NULL;
    for (int i = 0; i < N_FEET; i++) {
        PyObject* x = vec_or_none(has[i], v[i]);
        if (!x) { Py_DECREF(out); return NULL; }
        PyList_SET_ITEM(out, i, x);
    }
    return out;
}

static int set_list(PyObject* seq, int* has, double (*v)[3], const char* what) {
    PyObject* fast = PySequence_Fast(seq, what);
    if (!fast) return -1;
    if (PySequence_Fast_GET_SIZE(fast) != N_FEET) {
        Py_DECREF(fast);
        PyErr_Format(PyExc_ValueError, "%s: expected %d entries", what, N_FEET);
        return -1;
    }
    for (int i = 0; i < N_FEET; i++) {
        PyObject* x = PySequence_Fast_GET_ITEM(fast, i);
        if (x == Py_None) { has[i] = 0; continue; }
        if (!PyArg_ParseTuple(x, "ddd", &v[i][0], &v[i][1], &v[i][2])) { Py_DECREF(fast); return -1; }
        has[i] = 1;
    }
    Py_DECREF(fast);
    return 0;
}

static int Feet_init(Feet* self, PyObject* args, PyObject* kw) {
    static char* names[] = {"body", "links", "k", "d", NULL};
    PyObject* links;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "iOdd", names, &self->body, &links, &self->k, &self->d))
        return -1;
    if (!PyArg_ParseTuple(links, "iiii", &self->links[0], &self->links[1], &self->links[2], &self->links[3]))
        return -1;
    for (int i = 0; i < N_FEET; i++) {
        self->gain[i] = 1.0;
        self->has_anchor[i] = self->has_last[i] = 0;
    }
    return 0;
}

static PyObject* Feet_get_last(Feet* self, void* c) { return list_of(self->has_last, self->last); }
static PyObject* Feet_get_anchors(Feet* self, void* c) { return list_of(self->has_anchor, self->anchor); }
static int Feet_set_anchors(Feet* self, PyObject* v, void* c) {
    return set_list(v, self->has_anchor, self->anchor, "anchors");
}
static PyObject* Feet_get_gain(Feet* self, void* c) {
    return Py_BuildValue("[dddd]", self->gain[0], self->gain[1], self->gain[2], self->gain[3]);
}
static int Feet_set_gain(Feet* self, PyObject* v, void* c) {
    PyObject* fast = PySequence_Fast(v, "gain");
    if (!fast) return -1;
    if (PySequence_Fast_GET_SIZE(fast) != N_FEET) {
        Py_DECREF(fast);
        PyErr_SetString(PyExc_ValueError, "gain: expected 4 entries");
        return -1;
    }
    for (int i = 0; i < N_FEET; i++) {
        double g = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(fast, i));
        if (g == -1.0 && PyErr_Occurred()) { Py_DECREF(fast); return -1; }
        self->gain[i] = g;
    }
    Py_DECREF(fast);
    return 0;
}

static PyObject* Feet_lift(Feet* self, PyObject* unused) {
    for (int i = 0; i < N_FEET; i++) self->has_anchor[i] = self->has_last[i] = 0;
    Py_RETURN_NONE;
}

static PyObject* Feet_state(Feet* self, PyObject* unused) {
    PyObject* a = list_of(self->has_anchor, self->anchor);
    PyObject* l = a ? list_of(self->has_last, self->last) : NULL;
    if (!l) { Py_XDECREF(a); return NULL; }
    return Py_BuildValue("(NN)", a, l);
}

static PyObject* Feet_restore(Feet* self, PyObject* state) {
    PyObject *a, *l;
    if (!PyArg_ParseTuple(state, "OO", &a, &l)) return NULL;
    int ha[N_FEET], hl[N_FEET];
    double va[N_FEET][3], vl[N_FEET][3];
    if (set_list(a, ha, va, "anchors") < 0 || set_list(l, hl, vl, "last") < 0) return NULL;
    memcpy(self->has_anchor, ha, sizeof ha);
    memcpy(self->anchor, va, sizeof va);
    memcpy(self->has_last, hl, sizeof hl);
    memcpy(self->last, vl, sizeof vl);
    Py_RETURN_NONE;
}

static PyMethodDef Feet_methods[] = {
    {"lift", (PyCFunction)Feet_lift, METH_NOARGS, "Every foot in the air: all anchors dropped, no forces."},
    {"state", (PyCFunction)Feet_state, METH_NOARGS, "(anchors, last forces), as AnchorFriction.state."},
    {"restore", (PyCFunction)Feet_restore, METH_O, "Restore a state()."},
    {NULL}
};

static PyGetSetDef Feet_getset[] = {
    {"last", (getter)Feet_get_last, NULL, "the forces of the last substep (None: none)", NULL},
    {"anchors", (getter)Feet_get_anchors, (setter)Feet_set_anchors, "the feet's anchors (None: in the air)", NULL},
    {"gain", (getter)Feet_get_gain, (setter)Feet_set_gain, "per foot, a factor on its friction", NULL},
    {NULL}
};

static PyTypeObject FeetType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "world._anchor.Feet",
    .tp_basicsize = sizeof(Feet),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "One robot's feet under the anchor model (AnchorFriction's state, kept in C).",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Feet_init,
    .tp_methods = Feet_methods,
    .tp_getset = Feet_getset,
};

/* --- the model: AnchorFriction.step, term by term */
typedef struct {
    int leg;
    double nx, ny, nz, force, mu_x, mu_y;
    const double* pos;
    const double* vel;
} Foot;

static void model(Feet* f, const Foot* feet, int n, double fx, double fy, double fz,
                  int* has_out, double (*out)[3]) {
    const double k = f->k, dmp = f->d;
    int has_anchor[N_FEET] = {0, 0, 0, 0};
    double anchors[N_FEET][3];
    int flat_done = 0, flat_ok = 0;
    double fax = 0, fay = 0, fbx = 0, fby = 0;
    int have_last_n = 0;
    double lnx = 0, lny = 0, lnz = 0;
    int frame_ok = 0;
    double ax = 0, ay = 0, az = 0, bx = 0, by = 0, bz = 0;
    for (int i = 0; i < N_FEET; i++) has_out[i] = 0;
    for (int j = 0; j < n; j++) {
        const Foot* c = &feet[j];
        const int i = c->leg;
        if (c->force <= 0.0) continue;
        if (c->nx == 0.0 && c->ny == 0.0 && c->nz > 0.0) {
            if (!flat_done) {
                flat_done = 1;
                double lt = sqrt(fx * fx + fy * fy);
                flat_ok = lt >= 1e-9;
                if (flat_ok) { fax = fx / lt; fay = fy / lt; fbx = -fy / lt; fby = fx / lt; }
            }
            if (!flat_ok) continue;
            double px = c->pos[0], py = c->pos[1], pz = c->pos[2];
            double vx = c->vel[0], vy = c->vel[1];
            double d1, d2;
            if (!f->has_anchor[i]) {
                d1 = d2 = 0.0;
            } else {
                double dx = px - f->anchor[i][0], dy = py - f->anchor[i][1];
                d1 = dx * fax + dy * fay;
                d2 = dx * fbx + dy * fby;
            }
            double f1 = -k * d1 - dmp * (vx * fax + vy * fay);
            double cap = c->mu_x * c->force;
            if (fabs(f1) > cap) { f1 = copysign(cap, f1); d1 = -f1 / k; }
            double f2 = -k * d2 - dmp * (vx * fbx + vy * fby);
            cap = c->mu_y * c->force;
            if (fabs(f2) > cap) { f2 = copysign(cap, f2); d2 = -f2 / k; }
            has_anchor[i] = 1;
            anchors[i][0] = px - d1 * fax - d2 * fbx;
            anchors[i][1] = py - d1 * fay - d2 * fby;
            anchors[i][2] = pz;
            has_out[i] = 1;
            out[i][0] = f1 * fax + f2 * fbx;
            out[i][1] = f1 * fay + f2 * fby;
            out[i][2] = 0.0;
            continue;
        }
        double ln = sqrt(c->nx * c->nx + c->ny * c->ny + c->nz * c->nz);
        double nx = c->nx / ln, ny = c->ny / ln, nz = c->nz / ln;
        if (!have_last_n || nx != lnx || ny != lny || nz != lnz) {
            have_last_n = 1;
            lnx = nx; lny = ny; lnz = nz;
            double fn = fx * nx + fy * ny + fz * nz;
            ax = fx - fn * nx; ay = fy - fn * ny; az = fz - fn * nz;
            double lt = sqrt(ax * ax + ay * ay + az * az);
            if (lt < 1e-9) {
                frame_ok = 0;
            } else {
                frame_ok = 1;
                ax = ax / lt; ay = ay / lt; az = az / lt;
                bx = ny * az - nz * ay; by = nz * ax - nx * az; bz = nx * ay - ny * ax;
            }
        }
        if (!frame_ok) continue;
        double px = c->pos[0], py = c->pos[1], pz = c->pos[2];
        double vx = c->vel[0], vy = c->vel[1], vz = c->vel[2];
        double d1, d2;
        if (!f->has_anchor[i]) {
            d1 = d2 = 0.0;
        } else {
            double dx = px - f->anchor[i][0], dy = py - f->anchor[i][1], dz = pz - f->anchor[i][2];
            d1 = dx * ax + dy * ay + dz * az;
            d2 = dx * bx + dy * by + dz * bz;
        }
        double f1 = -k * d1 - dmp * (vx * ax + vy * ay + vz * az);
        double cap = c->mu_x * c->force;
        if (fabs(f1) > cap) { f1 = copysign(cap, f1); d1 = -f1 / k; }
        double f2 = -k * d2 - dmp * (vx * bx + vy * by + vz * bz);
        cap = c->mu_y * c->force;
        if (fabs(f2) > cap) { f2 = copysign(cap, f2); d2 = -f2 / k; }
        has_anchor[i] = 1;
        anchors[i][0] = px - d1 * ax - d2 * bx;
        anchors[i][1] = py - d1 * ay - d2 * by;
        anchors[i][2] = pz - d1 * az - d2 * bz;
        has_out[i] = 1;
        out[i][0] = f1 * ax + f2 * bx;
        out[i][1] = f1 * ay + f2 * by;
        out[i][2] = f1 * az + f2 * bz;
    }
    memcpy(f->has_anchor, has_anchor, sizeof has_anchor);
    memcpy(f->anchor, anchors, sizeof anchors);
}

/* --- Binding: one physics client */
typedef struct {
    PyObject_HEAD
    b3Client client;
    PyObject* mu_of;            /* (body, link) -> the surface's friction, called on a cache miss */
    int n_mu;
    int mu_body[MU_CACHE], mu_link[MU_CACHE];
    double mu_val[MU_CACHE];
} Binding;

static int Binding_mu(Binding* self, int body, int link, double* mu) {
    for (int i = 0; i < self->n_mu; i++)
        if (self->mu_body[i] == body && self->mu_link[i] == link) { *mu = self->mu_val[i]; return 0; }
    PyObject* r = PyObject_CallFunction(self->mu_of, "ii", body, link);
    if (!r) return -1;
    double v = PyFloat_AsDouble(r);
    Py_DECREF(r);
    if (v == -1.0 && PyErr_Occurred()) return -1;
    if (self->n_mu < MU_CACHE) {
        self->mu_body[self->n_mu] = body;
        self->mu_link[self->n_mu] = link;
        self->mu_val[self->n_mu] = v;
        self->n_mu++;
    }
    *mu = v;
    return 0;
}

static int Binding_init(Binding* self, PyObject* args, PyObject* kw) {
    static char* names[] = {"so_path", "table_offset", "client_id", "mu_of", NULL};
    const char* so_path;
    unsigned long long offset;
    int client_id;
    PyObject* mu_of;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "sKiO", names, &so_path, &offset, &client_id, &mu_of)) return -1;
    if (!api_ready && load_api(so_path) < 0) return -1;
    Dl_info info;
    if (!dladdr(*(void**)&api.submit, &info) || !info.dli_fbase) {
        PyErr_SetString(PyExc_RuntimeError, "cannot find where pybullet's module is loaded");
        return -1;
    }
    if (client_id < 0 || client_id >= 1024) {
        PyErr_SetString(PyExc_ValueError, "client_id out of range");
        return -1;
    }
    b3Client* table = (b3Client*)((char*)info.dli_fbase + offset);
    self->client = table[client_id];
    if (!self->client || !api.can_submit(self->client)) {
        PyErr_SetString(PyExc_RuntimeError, "no physics client at pybullet's table entry");
        return -1;
    }
    Py_INCREF(mu_of);
    Py_XSETREF(self->mu_of, mu_of);
    self->n_mu = 0;
    return 0;
}

static void Binding_dealloc(Binding* self) {
    Py_XDECREF(self->mu_of);
    Py_TYPE(self)->tp_free((PyObject*)self);
}

static PyObject* Binding_num_bodies(Binding* self, PyObject* unused) {
    return PyLong_FromLong(api.num_bodies(self->client));
}

static int contact_before(const struct b3ContactPointData* a, const struct b3ContactPointData* b) {
    /* world/sim.py's _CONTACT_ORDER: (link on A, position on A) */
    if (a->m_linkIndexA != b->m_linkIndexA) return a->m_linkIndexA < b->m_linkIndexA;
    for (int i = 0; i < 3; i++)
        if (a->m_positionOnAInWS[i] != b->m_positionOnAInWS[i])
            return a->m_positionOnAInWS[i] < b->m_positionOnAInWS[i];
    return 0;
}

/* One robot's substep: world/sim.py's _apply_foot_friction for one robot. */
static int robot_substep(Binding* self, Feet* f, double ff, double lateral) {
    b3Client cl = self->client;
    b3Command cmd = api.contacts_init(cl);
    api.contacts_body_a(cmd, f->body);
    api.submit(cl, cmd);
    struct b3ContactInformation ci;
    api.contacts_get(cl, &ci);
    int n = ci.m_numContactPoints < MAX_CONTACTS ? ci.m_numContactPoints : MAX_CONTACTS;
    const struct b3ContactPointData* cps[MAX_CONTACTS];
    for (int i = 0; i < n; i++) { /* a stable insertion sort, as Python's sorted */
        const struct b3ContactPointData* c = &ci.m_contactPointData[i];
        int j = i;
        while (j > 0 && contact_before(c, cps[j - 1])) { cps[j] = cps[j - 1]; j--; }
        cps[j] = c;
    }
    int down[N_FEET] = {0, 0, 0, 0};
    double acc[N_FEET][4];
    int last_body[N_FEET], last_link[N_FEET];  /* each foot's last contact's surface */
    for (int i = 0; i < n; i++) {
        const struct b3ContactPointData* c = cps[i];
        double fn = c->m_normalForce;
        if (fn <= 0.0 || c->m_bodyUniqueIdB == f->body) continue;
        int leg = -1;
        for (int l = 0; l < N_FEET; l++) if (f->links[l] == c->m_linkIndexA) { leg = l; break; }
        if (leg < 0) continue;
        const double* nb = c->m_contactNormalOnBInWS;
        if (!down[leg]) {
            down[leg] = 1;
            acc[leg][0] = 0.0 + fn * nb[0];
            acc[leg][1] = 0.0 + fn * nb[1];
            acc[leg][2] = 0.0 + fn * nb[2];
            acc[leg][3] = 0.0 + fn;
        } else {
            acc[leg][0] += fn * nb[0];
            acc[leg][1] += fn * nb[1];
            acc[leg][2] += fn * nb[2];
            acc[leg][3] += fn;
        }
        last_body[leg] = c->m_bodyUniqueIdB;
        last_link[leg] = c->m_linkIndexB;
    }
    int any = down[0] | down[1] | down[2] | down[3];
    if (!any) {
        for (int i = 0; i < N_FEET; i++) f->has_anchor[i] = f->has_last[i] = 0;
        return 0;
    }
    /* the contact data lives in the client's buffer, which any later command (the state
       request, or a getDynamicsInfo behind mu_of) may reuse: only copies from here on */
    Foot feet[N_FEET];
    int nf = 0;
    for (int leg = 0; leg < N_FEET; leg++) {
        if (!down[leg]) continue;
        double mu;
        if (Binding_mu(self, last_body[leg], last_link[leg], &mu) < 0) return -1;
        double mx = ff * mu * f->gain[leg];
        Foot* ft = &feet[nf++];
        ft->leg = leg;
        ft->nx = acc[leg][0]; ft->ny = acc[leg][1]; ft->nz = acc[leg][2]; ft->force = acc[leg][3];
        ft->mu_x = mx; ft->mu_y = mx * lateral;
    }
    cmd = api.state_init(cl, f->body);
    api.state_link_velocity(cmd, 1);
    b3Status st = api.submit(cl, cmd);
    const double* q = NULL;
    api.state_actual(st, NULL, NULL, NULL, NULL, &q, NULL, NULL);
    struct b3LinkState ls[N_FEET];
    for (int j = 0; j < nf; j++) {
        api.link_state(cl, st, f->links[feet[j].leg], &ls[j]);
        feet[j].pos = ls[j].m_worldPosition;
        feet[j].vel = ls[j].m_worldLinearVelocity;
    }
    /* the body's forward axis: the first column of its rotation matrix (b3Matrix3x3::setRotation) */
    double qx = q[3], qy = q[4], qz = q[5], qw = q[6];
    double d = qx * qx + qy * qy + qz * qz + qw * qw;
    double s = 2.0 / d;
    double ys = qy * s, zs = qz * s;
    double wy = qw * ys, wz = qw * zs;
    double xy = qx * ys, xz = qx * zs, yy = qy * ys, zz = qz * zs;
    double fx = 1.0 - (yy + zz), fy = xy + wz, fz = xz - wy;
    int has_out[N_FEET];
    double out[N_FEET][3];
    model(f, feet, nf, fx, fy, fz, has_out, out);
    memcpy(f->has_last, has_out, sizeof has_out);
    memcpy(f->last, out, sizeof out);
    for (int j = 0; j < nf; j++) {
        int leg = feet[j].leg;
        if (!has_out[leg]) continue;
        b3Command fc = api.force_init(cl);
        api.force_add(fc, f->body, f->links[leg], out[leg], ls[j].m_worldPosition, EF_WORLD_FRAME);
        api.submit(cl, fc);
    }
    return 0;
}

static PyObject* Binding_substep(Binding* self, PyObject* args) {
    PyObject* seq;
    double ff, lateral;
    if (!PyArg_ParseTuple(args, "Odd", &seq, &ff, &lateral)) return NULL;
    PyObject* fast = PySequence_Fast(seq, "substep: expected a sequence of Feet");
    if (!fast) return NULL;
    Py_ssize_t n = PySequence_Fast_GET_SIZE(fast);
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject* x = PySequence_Fast_GET_ITEM(fast, i);
        if (!PyObject_TypeCheck(x, &FeetType)) {
            Py_DECREF(fast);
            PyErr_SetString(PyExc_TypeError, "substep: expected Feet");
            return NULL;
        }
        if (robot_substep(self, (Feet*)x, ff, lateral) < 0) { Py_DECREF(fast); return NULL; }
    }
    Py_DECREF(fast);
    Py_RETURN_NONE;
}

static PyMethodDef Binding_methods[] = {
    {"substep", (PyCFunction)Binding_substep, METH_VARARGS,
     "substep(feet, foot_friction, foot_lateral): the anchor model's forces for this substep, applied."},
    {"num_bodies", (PyCFunction)Binding_num_bodies, METH_NOARGS, "the client's body count (a check of the handle)"},
    {NULL}
};

static PyTypeObject BindingType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "world._anchor.Binding",
    .tp_basicsize = sizeof(Binding),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Bullet's C API for one PyBullet physics client.",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Binding_init,
    .tp_dealloc = (destructor)Binding_dealloc,
    .tp_methods = Binding_methods,
};

static struct PyModuleDef moduledef = {
    PyModuleDef_HEAD_INIT, "world._anchor", "The anchor foot-friction model in C (see world/anchor_c.py).", -1, NULL
};

PyMODINIT_FUNC PyInit__anchor(void) {
    if (PyType_Ready(&FeetType) < 0 || PyType_Ready(&BindingType) < 0) return NULL;
    PyObject* m = PyModule_Create(&moduledef);
    if (!m) return NULL;
    Py_INCREF(&FeetType);
    Py_INCREF(&BindingType);
    if (PyModule_AddObject(m, "Feet", (PyObject*)&FeetType) < 0 ||
        PyModule_AddObject(m, "Binding", (PyObject*)&BindingType) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
