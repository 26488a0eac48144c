import csv, json, subprocess, sys, math, statistics
rows = list(csv.DictReader(open(sys.argv[1])))[::int(sys.argv[2])]
ef=[]; ez=[]
for r in rows:
    if r.get('identified','1') in ('0',): continue
    pose=','.join(str(math.degrees(float(r[f'q{j}_rad']))) for j in range(1,7))
    out=json.loads(subprocess.run(['build/settle','modes','--robot','cr16','--payload-kg',r['payload_kg'],'--pose-deg',pose,'--format','json'],capture_output=True,text=True).stdout)
    m=out['modes'][0]
    ef.append(abs(float(r['frequency_hz'])/m['frequency_hz']-1)); ez.append(abs(float(r['damping_ratio'])/m['damping_ratio']-1))
print("over 2%%:", sum(e>0.02 for e in ef)); print(len(ef),'freq err median %.3f%% max %.3f%%'%(100*statistics.median(ef),100*max(ef)),'damp err median %.2f%% max %.2f%%'%(100*statistics.median(ez),100*max(ez)))
