# Usage: python3 tests/data/golden/noise_first_draws_verify.py tests/data/golden/noise_first_draws.json
# Independent check of tests/data/golden/noise_first_draws.json: a plain-Python ChaCha8
# (Bernstein 2008; rand_chacha layout: key words 4..11, 64-bit block counter in words 12–13,
# 64-bit stream id in words 14–15) and the Box–Muller formula of src/noise/stream.rs.
import json, math, struct, sys
M=0xffffffff
def rotl(x,n): return ((x<<n)|(x>>(32-n)))&M
def qr(s,a,b,c,d):
    s[a]=(s[a]+s[b])&M; s[d]=rotl(s[d]^s[a],16)
    s[c]=(s[c]+s[d])&M; s[b]=rotl(s[b]^s[c],12)
    s[a]=(s[a]+s[b])&M; s[d]=rotl(s[d]^s[a],8)
    s[c]=(s[c]+s[d])&M; s[b]=rotl(s[b]^s[c],7)
def block(key, counter, stream):
    st=[0x61707865,0x3320646e,0x79622d32,0x6b206574]+list(struct.unpack('<8I',key))+[counter&M,counter>>32,stream&M,stream>>32]
    w=st[:]
    for _ in range(4):
        qr(w,0,4,8,12);qr(w,1,5,9,13);qr(w,2,6,10,14);qr(w,3,7,11,15)
        qr(w,0,5,10,15);qr(w,1,6,11,12);qr(w,2,7,8,13);qr(w,3,4,9,14)
    return [(a+b)&M for a,b in zip(w,st)]
def words_u64(seed,pid,slot,real,n):
    key=struct.pack('<4Q',seed,pid,slot,0)
    u32=[]; c=0
    while len(u32)<2*n: u32+=block(key,c,real); c+=1
    return [u32[2*i] | (u32[2*i+1]<<32) for i in range(n)]
def bm(w1,w2):
    u1=((w1>>11)+1)*2.0**-53; u2=(w2>>11)*2.0**-53
    r=math.sqrt(-2*math.log(u1)); return r*math.cos(2*math.pi*u2), r*math.sin(2*math.pi*u2)
data=json.load(open(sys.argv[1]))
worst=0
for e in data["draws"]:
    w=words_u64(data["seed"],e["id"],e["slot"],data["realisation"],8)
    assert [int(x,16) for x in e["words_u64"]]==w[:4], e["purpose"]
    n=[v for i in range(4) for v in bm(w[2*i],w[2*i+1])]
    worst=max(worst,max(abs(a-b) for a,b in zip(n,e["normals"])))
print("words identical; max |normal difference| =",worst)
