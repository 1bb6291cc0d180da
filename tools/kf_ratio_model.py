"""Issue 7: why tuning from a YAML helps only when its IMU and GNSS noise are off by different
factors. Two-state Kalman filter (position, velocity; velocity random walk q from the VRW;
white GNSS position noise r; 1 Hz updates; error scored at 10 Hz between updates). Prints the
2D-RMSE gain of the true noise over a YAML that states q/k^2 and r/g^2 (IMU k x, GNSS g x worse
than the YAML says). The Kalman gain depends on q/r only: k = g gives no gain.
Run: python3 tools/kf_ratio_model.py (numpy)."""
import numpy as np
def run(qt, rt, qf, rf, dt=1.0, n=2000):
    F=np.array([[1,dt],[0,1]]); Qc=lambda q,d: q*np.array([[d**3/3,d**2/2],[d**2/2,d]])
    H=np.array([[1.0,0]])
    # filter gain steady state
    P=np.eye(2)
    for _ in range(n):
        P=F@P@F.T+Qc(qf,dt); S=H@P@H.T+rf; K=P@H.T/S; P=(np.eye(2)-K@H)@P
    # true error cov with that gain; sample 10 sub-epochs
    E=np.eye(2)
    for _ in range(n):
        E=F@E@F.T+Qc(qt,dt); A=np.eye(2)-K@H; E=A@E@A.T+K@K.T*rt
    vals=[]
    for k in range(10):
        d=k*dt/10; Fd=np.array([[1,d],[0,1]]); Ed=Fd@E@Fd.T+Qc(qt,d); vals.append(Ed[0,0])
    return np.sqrt(np.mean(vals))
# position-equivalent: q from vrw
vrw=0.03/60*4  # m/s/sqrt(s) x4
for gm in [1.0,1.5,2,3,6,12]:
    r_rep=0.01**2
    qt=vrw**2; rt=(gm*0.01)**2
    qf=(0.03/60)**2; rf=r_rep
    opt=run(qt,rt,qt,rt); y=run(qt,rt,qf,rf)
    print(f"gnss x{gm}: opt {opt*100:.2f} cm yaml {y*100:.2f} cm  gain {100*(1-opt/y):.1f}%")
print()
for m in [3,4,6,8]:
  row=[]
  for gm in [1.0,1.25,1.5,2.0]:
    qt=(0.03/60*m)**2; rt=(gm*0.01)**2; qf=(0.03/60)**2; rf=0.01**2
    opt=run(qt,rt,qt,rt); y=run(qt,rt,qf,rf); row.append(f"g{gm}:{100*(1-opt/y):.0f}%")
  print("imu x",m," ".join(row))
